// Training of joint angular dictionaries (spec section 6.9; issue 13): Algorithm 1 with the
// (nL nV) x r basis J as its third mode. Native against reference iterations, the rectangular polar
// factor, the pair-mode basis (exact and randomized), planted recovery, HOSVD, checkpoints.
#include <catch2/catch.hpp>
#include <cstdio>
#include <unistd.h>

#include "btfz/engine/native.hpp"
#include "btfz/half.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

namespace {

// count points in the span of a planted joint ensemble: point p on dictionary p % K, nnz core
// coefficients of |s| in [1, 5], plus noise.
test::Planted planted_joint(uint32_t K, const Shape& s, uint32_t r, uint32_t count, uint32_t nnz, double noise,
                            uint64_t seed) {
    return test::planted(K, s, count, nnz, noise, seed, r);
}

using test::subspace_cos2;

}  // namespace

TEST_CASE("joint training: native and reference iterations agree", "[train][joint]") {
    struct Case {
        Shape s;
        uint32_t r;
    };
    const Case c = GENERATE(Case{{4, 3, 5, 6}, 8}, Case{{17, 16, 2, 3}, 4}, Case{{3, 2, 4, 4}, 16});
    const uint32_t K = 3, tau = 10;
    auto pl = planted_joint(K, c.s, c.r, 30, tau, 0.05, 21);
    engine::MemoryTrainingSet data(c.s, pl.X);
    engine::TrainParams p;
    p.K = K;
    p.tau = tau;
    p.batch = 16;
    p.joint_rank = c.r;
    auto ref = engine::make_reference_train_backend();
    auto nat = engine::make_native_train_backend(2);
    Ensemble er = engine::random_orthonormal_ensemble(K, c.s, 3, c.r), en = er;
    for (int it = 0; it < 3; ++it) {
        const double beta = 50.0 * (1 << it);
        auto ar = engine::train_iteration(data, p, *ref, beta, er);
        auto an = engine::train_iteration(data, p, *nat, beta, en);
        REQUIRE(ar.points == an.points);
        CHECK(ar.pairs == an.pairs);
        CHECK(an.free_energy == Approx(ar.free_energy).epsilon(1e-5));
        CHECK(an.min_error == Approx(ar.min_error).epsilon(1e-5));
        CHECK(ar.Z[2].size() == uint64_t(K) * c.s.nL * c.s.nV * c.r);
        CHECK(ar.Z[3].empty());
        CHECK(an.Z[3].empty());
        for (int j = 0; j < 3; ++j) {
            double d = 0;
            for (size_t i = 0; i < ar.Z[j].size(); ++i) d = std::max(d, std::fabs(ar.Z[j][i] - an.Z[j][i]));
            INFO("iteration " << it << " mode " << j << " max |Z_ref - Z_native| " << d << " of " << test::max_abs(ar.Z[j]));
            CHECK(d <= 1e-5 * test::max_abs(ar.Z[j]));
            double du = 0;
            for (size_t i = 0; i < er.mode[j].size(); ++i) du = std::max(du, double(std::fabs(er.mode[j][i] - en.mode[j][i])));
            CHECK(du < 1e-3);
        }
        CHECK(en.joint_rank == c.r);
        CHECK(engine::orthonormality_error(en) < 1e-5);
    }
}

TEST_CASE("joint training: the polar factor of a rectangular Z", "[train][joint]") {
    const uint32_t n = 23, c = 7;
    engine::Rng rng(4);
    std::vector<double> Z(uint64_t(n) * c), U;
    for (auto& z : Z) z = rng.normal();
    std::vector<float> fallback(Z.size(), 0.f);
    REQUIRE(engine::polar_factor(Z.data(), n, c, fallback.data(), U));
    // Orthonormal columns, and Z = U H with H = U^T Z symmetric positive definite (the polar form).
    double worst_o = 0, worst_s = 0, worst_z = 0;
    std::vector<double> H(uint64_t(c) * c);
    for (uint32_t a = 0; a < c; ++a)
        for (uint32_t b = 0; b < c; ++b) {
            double uu = 0, uz = 0;
            for (uint32_t i = 0; i < n; ++i) {
                uu += U[a * n + i] * U[b * n + i];
                uz += U[a * n + i] * Z[b * n + i];
            }
            worst_o = std::max(worst_o, std::fabs(uu - (a == b)));
            H[b * c + a] = uz;
        }
    for (uint32_t a = 0; a < c; ++a) {
        CHECK(H[a * c + a] > 0);
        for (uint32_t b = 0; b < c; ++b) worst_s = std::max(worst_s, std::fabs(H[b * c + a] - H[a * c + b]));
    }
    for (uint32_t b = 0; b < c; ++b)
        for (uint32_t i = 0; i < n; ++i) {
            double z = 0;
            for (uint32_t a = 0; a < c; ++a) z += U[a * n + i] * H[b * c + a];
            worst_z = std::max(worst_z, std::fabs(z - Z[b * n + i]));
        }
    CHECK(worst_o < 1e-12);
    CHECK(worst_s < 1e-10);
    CHECK(worst_z < 1e-10);
    // A rank-deficient Z (one column zero) is completed from the fallback and stays orthonormal.
    for (uint32_t i = 0; i < n; ++i) Z[3 * n + i] = 0;
    Ensemble prev = engine::random_orthonormal_ensemble(1, Shape{1, 1, n, 1}, 2, c);
    REQUIRE(engine::polar_factor(Z.data(), n, c, prev.mode[2].data(), U));
    worst_o = 0;
    for (uint32_t a = 0; a < c; ++a)
        for (uint32_t b = 0; b < c; ++b) {
            double uu = 0;
            for (uint32_t i = 0; i < n; ++i) uu += U[a * n + i] * U[b * n + i];
            worst_o = std::max(worst_o, std::fabs(uu - (a == b)));
        }
    CHECK(worst_o < 1e-10);
    CHECK_THROWS_WITH(engine::polar_factor(Z.data(), 3, 5, fallback.data(), U), Catch::Contains("more columns"));
}

TEST_CASE("joint training: the pair-mode basis spans the data's pair subspace (exact and randomized)", "[train][joint]") {
    // Exact Gram path (A = 48) and randomized range finder (A = 65 * 65 = 4225 > kPairGramMax).
    const Shape s = GENERATE(Shape{4, 3, 6, 8}, Shape{2, 2, 65, 65});
    const uint32_t r = 6, A = s.nL * s.nV;
    auto pl = planted_joint(1, s, r, 40, 10, 0.0, 9);
    engine::MemoryTrainingSet data(s, pl.X);
    const auto J = engine::pair_mode_basis(data, r, 1);
    REQUIRE(J.size() == uint64_t(A) * r);
    const double cos2 = subspace_cos2(J.data(), pl.truth.mode[2].data(), A, r);
    INFO("A = " << A << " mean cos^2 of the principal angles " << cos2);
    CHECK(cos2 > 0.9999);
    CHECK(subspace_cos2(J.data(), J.data(), A, r) == Approx(1.0).epsilon(1e-6));
    CHECK_THROWS_WITH(engine::pair_mode_basis(data, A + 1, 1), Catch::Contains("joint rank"));
    CHECK_THROWS_WITH(engine::pair_mode_basis(data, 0, 1), Catch::Contains("joint rank 0"));
}

TEST_CASE("joint training recovers a planted joint ensemble (random start, native backend)", "[train][joint][planted]") {
    auto be = engine::make_native_train_backend(2);
    test::planted_joint_recovery(*be, "native");
}

TEST_CASE("joint training: the data start, HOSVD, checkpoints and refusals", "[train][joint]") {
    const Shape s{3, 3, 5, 4};
    const uint32_t r = 5;
    auto pl = planted_joint(1, s, r, 30, 8, 0.0, 3);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.K = 3;
    p.tau = 8;
    p.joint_rank = r;
    // The data start: every dictionary's J spans the data's pair subspace; U1, U2 seeded random.
    const auto st = engine::initial_train_state(data, p);
    const auto rnd = engine::initial_train_state(s, p);
    REQUIRE(st.ensemble.joint_rank == r);
    CHECK(st.ensemble.mode[0] == rnd.ensemble.mode[0]);
    for (uint32_t k = 0; k < p.K; ++k)
        CHECK(subspace_cos2(st.ensemble.mode[2].data() + uint64_t(k) * 20 * r, pl.truth.mode[2].data(), 20, r) > 0.9999);
    // K = 1 HOSVD: the full core (tau = m1 m2 r) reconstructs data in the subspace exactly.
    const Ensemble h = engine::hosvd_joint_ensemble(data, r, 1);
    CHECK(h.K == 1);
    CHECK(engine::orthonormality_error(h) < 1e-5);
    auto k = engine::make_native_kernels(2);
    k->set_ensemble(h);
    engine::EncodeParams ep;
    ep.tau = uint32_t(h.core_size());
    ep.early_stop = false;
    std::vector<engine::PointCode> codes(30);
    k->encode(pl.X.data(), 30, ep, codes.data());
    double energy = 0;
    for (float v : pl.X) energy += double(v) * v;
    for (const auto& c : codes) CHECK(c.error <= 1e-9 * energy);
    // Checkpoints carry the joint rank and resume into the same state.
    char tmpl[] = "/tmp/btfz_joint_ckpt_XXXXXX";
    const int fd = mkstemp(tmpl);
    REQUIRE(fd >= 0);
    close(fd);
    engine::TrainCheckpoint ck;
    ck.params_json = "{}";
    ck.channel_names = {'Y'};
    ck.states = {st};
    engine::write_train_checkpoint(tmpl, ck);
    const auto back = engine::read_train_checkpoint(tmpl);
    std::remove(tmpl);
    REQUIRE(back.states.size() == 1);
    CHECK(back.states[0].ensemble.joint_rank == r);
    for (int j = 0; j < 4; ++j) CHECK(back.states[0].ensemble.mode[j] == st.ensemble.mode[j]);
    CHECK(engine::train_state_json(p, st).find("\"joint_rank\":5") != std::string::npos);
    // Refusals: a state of the other kind; a rank above nL nV; tau above the core.
    auto be = engine::make_native_train_backend(1);
    engine::TrainParams sep = p;
    sep.joint_rank = 0;
    auto copy = st;
    CHECK_THROWS_WITH(engine::train(data, sep, *be, copy), Catch::Contains("joint rank 5"));
    engine::TrainParams bad = p;
    bad.joint_rank = 21;
    CHECK_THROWS_WITH(engine::initial_train_state(s, bad), Catch::Contains("joint rank = 21") && Catch::Contains("1..20"));
    bad = p;
    bad.joint_rank = 1;
    bad.tau = 10;  // core 3 * 3 * 1 = 9
    CHECK_THROWS_WITH(engine::initial_train_state(s, bad), Catch::Contains("tau = 10") && Catch::Contains("m1*m2*r"));
}

TEST_CASE("joint training: a stored joint channel rebuilds its data points (SparseChannelTrainingSet)", "[train][joint]") {
    const Shape s{3, 2, 4, 5};
    const uint32_t r = 7;
    SparseChannel ch;
    ch.ensemble = engine::random_orthonormal_ensemble(2, s, 4, r);
    const uint64_t C = ch.ensemble.core_size();  // 42
    // Patch 0: two coefficients on dictionary 1; patch 1: one on dictionary 0 at the last location.
    ch.membership = {1, 0};
    ch.counts = {2, 1};
    ch.locations = {5, 17, uint32_t(C - 1)};
    ch.values = {float_to_half(2.0f), float_to_half(-0.5f), float_to_half(1.0f)};
    engine::SparseChannelTrainingSet set(ch, s, engine::make_native_kernels(1));
    REQUIRE(set.count() == 2);
    std::vector<float> got(2 * s.size()), want(2 * s.size()), S(2 * C, 0.f);
    set.read(0, 2, got.data());
    S[5] = 2.0f;
    S[17] = -0.5f;
    S[C + C - 1] = 1.0f;
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(ch.ensemble);
    ref->reconstruct(S.data(), ch.membership.data(), 2, want.data());
    for (size_t i = 0; i < got.size(); ++i) CHECK(got[i] == Approx(want[i]).margin(1e-5));
    SparseChannel bad = ch;
    bad.locations[2] = uint32_t(C);
    CHECK_THROWS_WITH(engine::SparseChannelTrainingSet(bad, s, engine::make_native_kernels(1)),
                      Catch::Contains("past the core tensor"));
}

TEST_CASE("one native backend trains a joint channel then a separable one (kinds per channel)", "[train][joint]") {
    // btfz train --joint-rank R,0,0 trains the channels one after the other on one backend: its
    // per-thread buffers must follow the core size of each kind (m1 m2 r, then m1 m2 nL nV).
    const Shape s{4, 4, 6, 6};
    auto pl = planted_joint(2, s, 4, 40, 4, 0.01, 21);
    engine::MemoryTrainingSet data(s, pl.X);
    auto be = engine::make_native_train_backend(2);
    engine::TrainParams p;
    p.K = 2;
    p.tau = 8;
    p.seed = 3;
    p.batch = 20;
    p.max_rounds = 2;
    p.max_iterations = 2;
    for (uint32_t r : {4u, 0u, 6u, 0u}) {
        p.joint_rank = r;
        auto st = engine::initial_train_state(data, p);
        REQUIRE(engine::train(data, p, *be, st));
        CHECK(st.ensemble.joint_rank == r);
        CHECK(st.ensemble.mode[3].empty() == (r != 0));
        for (const auto& rr : st.rounds)
            for (double e : rr.mean_error) CHECK(std::isfinite(e));
    }
}
