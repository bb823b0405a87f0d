// Vulkan training (SparseBTF Algorithm 1) of joint angular dictionaries (spec section 6.9) against
// the native trainer, the ground truth: single iterations on both Vulkan paths (fused and split, with
// the K matrices of a mode in one buffer or one each),
// a short full training, and the recovery of a planted joint ensemble (the data of the native test
// in test_joint_train.cpp). Skips where no Vulkan device exists.
#include <catch2/catch.hpp>
#include <cstdio>

#include "btfz/engine/native.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

namespace {

bool have_vulkan() { return !engine::list_devices().empty(); }

double max_diff(const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(a[i] - b[i]));
    return d;
}

double max_diff(const std::vector<float>& a, const std::vector<float>& b) {
    double d = 0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, double(std::fabs(a[i] - b[i])));
    return d;
}

using test::subspace_cos2;

}  // namespace

TEST_CASE("vulkan joint training: iterations agree with the native trainer (fused and split paths, shared and per-dictionary matrices)", "[train][vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    struct Case {
        Shape s;
        uint32_t r, K;
    };
    // r < nL nV with odd extents; r = nL nV (a square J over 24 pairs) with A % 4 == 0.
    const Case c = GENERATE(Case{{4, 4, 5, 5}, 7, 2}, Case{{3, 3, 4, 6}, 24, 3});
    const bool split = GENERATE(false, true);
    // Per-dictionary matrix buffers, one product dispatch per k: what a J too large for one binding
    // takes (K = 8, r = 256 at UBO2014's 22801 pairs is 187 MB, lavapipe binds 128 MiB).
    const bool per_k = GENERATE(false, true);
    INFO("shape " << c.s.m1 << "x" << c.s.m2 << "x" << c.s.nL << "x" << c.s.nV << " r " << c.r << " K " << c.K
                  << " split " << split << " per-dictionary matrices " << per_k);
    const uint32_t tau = 10;
    auto pl = test::planted(c.K, c.s, 40, tau, 0.05, 21, c.r);
    engine::MemoryTrainingSet data(c.s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;
    p.K = c.K;
    p.tau = tau;
    p.batch = 16;
    p.joint_rank = c.r;
    auto nat = engine::make_native_train_backend(2);
    auto vk = engine::make_vulkan_train_backend(test::context(), split, per_k);
    Ensemble en = engine::random_orthonormal_ensemble(c.K, c.s, 3, c.r), ev = en;
    for (int it = 0; it < 3; ++it) {
        const double beta = 0.05 * (1 << it);
        auto an = engine::train_iteration(data, p, *nat, beta, en);
        auto av = engine::train_iteration(data, p, *vk, beta, ev);
        INFO("iteration " << it);
        REQUIRE(an.points == av.points);
        CHECK(an.pairs == av.pairs);
        CHECK(av.free_energy == Approx(an.free_energy).epsilon(1e-5));
        CHECK(av.min_error == Approx(an.min_error).epsilon(1e-5));
        // Memberships: the mass of each dictionary and the hard assignment counts.
        for (uint32_t k = 0; k < c.K; ++k) {
            CHECK(av.mass[k] == Approx(an.mass[k]).epsilon(1e-5).margin(1e-6));
            CHECK(av.hard[k] == an.hard[k]);
        }
        CHECK(av.Z[3].empty());
        REQUIRE(av.Z[2].size() == uint64_t(c.K) * c.s.nL * c.s.nV * c.r);
        for (int j = 0; j < 3; ++j) {
            const double d = max_diff(an.Z[j], av.Z[j]);
            INFO("mode " << j + 1 << " max |Z_native - Z_vk| " << d << " of " << test::max_abs(an.Z[j]));
            CHECK(d <= 1e-4 * test::max_abs(an.Z[j]));
            const double du = max_diff(en.mode[j], ev.mode[j]);
            INFO("max |U_native - U_vk| " << du);
            CHECK(du < 1e-3);
        }
        CHECK(ev.joint_rank == c.r);
        CHECK(ev.mode[3].empty());
        CHECK(engine::orthonormality_error(ev) < 1e-5);
    }
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("vulkan joint training: a short full training matches the native one", "[train][vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const Shape s{4, 4, 5, 5};
    const uint32_t K = 2, r = 7, tau = 8;
    auto pl = test::planted(K, s, 60, tau, 0.02, 5, r);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.K = K;
    p.tau = tau;
    p.seed = 3;
    p.batch = 30;
    p.joint_rank = r;
    p.max_rounds = 3;
    p.max_iterations = 3;
    auto nat = engine::make_native_train_backend(2);
    auto vk = engine::make_vulkan_train_backend(test::context());
    auto sn = engine::initial_train_state(data, p), sv = sn;
    engine::train(data, p, *nat, sn);
    engine::train(data, p, *vk, sv);
    REQUIRE(sn.rounds.size() == sv.rounds.size());
    for (size_t i = 0; i < sn.rounds.size(); ++i) {
        INFO("round " << i);
        CHECK(sv.rounds[i].beta == Approx(sn.rounds[i].beta).epsilon(1e-5));
        REQUIRE(sv.rounds[i].objective.size() == sn.rounds[i].objective.size());
        for (size_t q = 0; q < sn.rounds[i].objective.size(); ++q)
            CHECK(sv.rounds[i].objective[q] == Approx(sn.rounds[i].objective[q]).epsilon(1e-4));
    }
    CHECK(sv.beta == Approx(sn.beta).epsilon(1e-5));
    for (uint32_t k = 0; k < K; ++k) {
        CHECK(sv.mass[k] == Approx(sn.mass[k]).epsilon(1e-4).margin(1e-4));
        CHECK(sv.hard[k] == sn.hard[k]);
    }
    REQUIRE(sv.ensemble.joint_rank == r);
    for (int j = 0; j < 3; ++j) {
        const double du = max_diff(sn.ensemble.mode[j], sv.ensemble.mode[j]);
        INFO("mode " << j + 1 << " max |U_native - U_vk| after training " << du);
        CHECK(du < 2e-3);
    }
    std::printf("vulkan joint short training: rounds %zu, final objective native %.9g vulkan %.9g\n", sn.rounds.size(),
                sn.rounds.back().objective.back(), sv.rounds.back().objective.back());
}

TEST_CASE("vulkan joint training recovers a planted joint ensemble (random start)", "[train][vulkan][joint][planted]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    auto be = engine::make_vulkan_train_backend(test::context());
    test::planted_joint_recovery(*be, "vulkan");
    CHECK(test::context().validation_errors() == 0);
}
