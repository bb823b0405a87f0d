// The native CPU training backend agrees with the plain C++ reference, does not depend on the
// number of threads, and recovers a planted ensemble.
#include <catch2/catch.hpp>
#include <cstdio>

#include "btfz/engine/native.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

TEST_CASE("native and reference training iterations agree", "[train][native]") {
    // 4 x 3: fused patch modes; 17 x 16: unfused.
    const Shape shape = GENERATE(Shape{4, 3, 5, 6}, Shape{17, 16, 2, 3});
    const uint32_t K = 3, tau = 10;
    auto pl = test::planted(K, shape, 30, tau, 0.05, 21);
    engine::MemoryTrainingSet data(shape, pl.X);
    engine::TrainParams p;
    p.K = K;
    p.tau = tau;
    p.batch = 16;
    auto ref = engine::make_reference_train_backend();
    auto nat = engine::make_native_train_backend(2);
    Ensemble er = engine::random_orthonormal_ensemble(K, shape, 3), en = er;
    for (int it = 0; it < 3; ++it) {
        const double beta = 50.0 * (1 << it);
        auto ar = engine::train_iteration(data, p, *ref, beta, er);
        auto an = engine::train_iteration(data, p, *nat, beta, en);
        REQUIRE(ar.points == an.points);
        CHECK(ar.pairs == an.pairs);
        CHECK(an.free_energy == Approx(ar.free_energy).epsilon(1e-5));
        CHECK(an.min_error == Approx(ar.min_error).epsilon(1e-5));
        for (uint32_t k = 0; k < K; ++k) CHECK(an.mass[k] == Approx(ar.mass[k]).epsilon(1e-5));
        for (int j = 0; j < 4; ++j) {
            double d = 0;
            for (size_t i = 0; i < ar.Z[j].size(); ++i) d = std::max(d, std::fabs(ar.Z[j][i] - an.Z[j][i]));
            INFO("iteration " << it << " mode " << j << " max |Z_ref - Z_native| " << d << " of " << test::max_abs(ar.Z[j]));
            CHECK(d <= 1e-5 * test::max_abs(ar.Z[j]));
            double du = 0;
            for (size_t i = 0; i < er.mode[j].size(); ++i) du = std::max(du, double(std::fabs(er.mode[j][i] - en.mode[j][i])));
            CHECK(du < 1e-3);
        }
        CHECK(engine::orthonormality_error(en) < 1e-5);
    }
}

TEST_CASE("native training does not depend on the number of threads", "[train][native]") {
    const Shape s{4, 4, 7, 5};
    auto pl = test::planted(4, s, 40, 12, 0.05, 8);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.K = 4;
    p.tau = 12;
    p.batch = 16;
    std::vector<Ensemble> out;
    std::vector<engine::TrainAccum> acc;
    for (uint32_t threads : {1u, 2u, 3u}) {
        auto be = engine::make_native_train_backend(threads);
        Ensemble e = engine::random_orthonormal_ensemble(4, s, 2);
        acc.push_back(engine::train_iteration(data, p, *be, 0.5, e));
        out.push_back(e);
    }
    for (size_t r = 1; r < out.size(); ++r) {
        CHECK(acc[r].free_energy == acc[0].free_energy);
        for (int j = 0; j < 4; ++j) {
            CHECK(acc[r].Z[j] == acc[0].Z[j]);
            CHECK(out[r].mode[j] == out[0].mode[j]);
        }
    }
}

TEST_CASE("planted ensemble is recovered (native backend)", "[train][native][planted]") {
    const Shape s{4, 4, 6, 6};
    const uint32_t K = 3, nnz = 8;
    auto pl = test::planted(K, s, 120, nnz, 0.01, 11);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // as the Vulkan planted test
    p.K = K;
    p.tau = nnz;
    p.seed = 5;
    p.batch = 40;
    auto be = engine::make_native_train_backend();
    auto st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    double mean_ag = 0, min_ag = 0;
    auto perm = test::match(st.ensemble, pl.truth, &mean_ag, &min_ag);
    auto a = test::assign(st.ensemble, pl.X, nnz);
    uint32_t right = 0;
    for (size_t i = 0; i < a.size(); ++i) right += a[i] == perm[pl.dict[i]];
    std::printf("planted recovery (native): rounds %zu final beta %g agreement mean %.9f min %.9f assignments %u/%zu\n",
                st.rounds.size(), st.beta, mean_ag, min_ag, right, a.size());
    CHECK(min_ag > 0.99);
    CHECK(right >= 0.95 * a.size());
}
