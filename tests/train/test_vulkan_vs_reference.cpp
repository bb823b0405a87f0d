// The Vulkan training iteration agrees with the plain C++ reference at small sizes.
#include <catch2/catch.hpp>
#include <cstdio>

#include "train/train_fixture.hpp"

using namespace btfz;

TEST_CASE("Vulkan and reference iterations agree", "[train][vulkan]") {
    const bool split = GENERATE(false, true);  // fused path (default) and split path
    const bool per_k = GENERATE(false, true);  // a mode's K matrices in one buffer, or one each
    const Shape s{4, 3, 5, 6};  // odd sizes: no dimension a multiple of 4 except m1
    const uint32_t K = 3, tau = 10;
    auto pl = test::planted(K, s, 50, tau, 0.05, 21);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = K;
    p.tau = tau;
    p.batch = 16;
    auto ref = engine::make_reference_train_backend();
    auto vk = engine::make_vulkan_train_backend(test::context(), split, per_k);
    INFO("split path " << split << ", per-dictionary matrices " << per_k);
    Ensemble er = engine::random_orthonormal_ensemble(K, s, 3), ev = er;
    for (int it = 0; it < 3; ++it) {
        const double beta = 0.02 * (1 << it);
        const Ensemble before_r = er, before_v = ev;
        auto ar = engine::train_iteration(data, p, *ref, beta, er);
        auto av = engine::train_iteration(data, p, *vk, beta, ev);
        REQUIRE(ar.points == av.points);
        CHECK(ar.pairs == av.pairs);
        CHECK(av.free_energy == Approx(ar.free_energy).epsilon(1e-5));
        for (int j = 0; j < 4; ++j) {
            double d = 0;
            for (size_t i = 0; i < ar.Z[j].size(); ++i) d = std::max(d, std::fabs(ar.Z[j][i] - av.Z[j][i]));
            INFO("iteration " << it << " mode " << j << " max |Z_ref - Z_vk| " << d << " of " << test::max_abs(ar.Z[j]));
            CHECK(d <= 1e-4 * test::max_abs(ar.Z[j]));
            double du = 0;
            for (size_t i = 0; i < er.mode[j].size(); ++i) du = std::max(du, double(std::fabs(er.mode[j][i] - ev.mode[j][i])));
            INFO("max |U_ref - U_vk| " << du);
            CHECK(du < 1e-3);
        }
        CHECK(engine::orthonormality_error(ev) < 1e-5);
    }
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("planted ensemble is recovered (Vulkan backend)", "[train][vulkan][planted]") {
    const Shape s{4, 4, 6, 6};
    const uint32_t K = 3, nnz = 8;
    auto pl = test::planted(K, s, 120, nnz, 0.01, 11);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = K;
    p.tau = nnz;
    p.seed = 5;
    p.batch = 40;
    auto be = engine::make_vulkan_train_backend(test::context());
    auto st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    double mean_ag = 0, min_ag = 0;
    auto perm = test::match(st.ensemble, pl.truth, &mean_ag, &min_ag);
    auto a = test::assign(st.ensemble, pl.X, nnz);
    uint32_t right = 0;
    for (size_t i = 0; i < a.size(); ++i) right += a[i] == perm[pl.dict[i]];
    std::printf("planted recovery (vulkan): rounds %zu final beta %g agreement mean %.9f min %.9f assignments %u/%zu\n",
                st.rounds.size(), st.beta, mean_ag, min_ag, right, a.size());
    CHECK(min_ag > 0.99);
    CHECK(right >= 0.95 * a.size());
    CHECK(test::context().validation_errors() == 0);
}
