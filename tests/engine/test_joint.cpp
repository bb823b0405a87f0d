// Joint angular dictionaries (spec section 6.9; issue 13) in the engine's kernels: the native backend
// against the C++ reference on fresh random inputs (projection, reconstruction, Algorithm 2 with
// both error models, early stop on and off, keep_all), the energy error against the true
// reconstruction error, planted sparse joint data, and the refusals (check_ensemble).
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/native.hpp"
#include "encode_compare.hpp"
#include "engine_fixture.hpp"

using namespace btfz;

namespace {

uint64_t fresh_seed() {
    std::random_device rd;
    return (uint64_t(rd()) << 32) ^ rd();
}

// The true ||X - D_k s||^2 / N of a code, by reconstruction through `k`.
double true_error(engine::Kernels& k, const Ensemble& e, const float* x, const std::vector<uint32_t>& loc,
                  const std::vector<float>& val, uint8_t dict) {
    const uint64_t N = e.shape.size();
    std::vector<float> S(e.core_size(), 0.f), X(N);
    for (size_t z = 0; z < loc.size(); ++z) S[loc[z]] = val[z];
    k.reconstruct(S.data(), &dict, 1, X.data());
    double err = 0;
    for (uint64_t i = 0; i < N; ++i) err += (double(x[i]) - X[i]) * (double(x[i]) - X[i]);
    return err / double(N);
}

}  // namespace

TEST_CASE("joint kind: the model's sizes and the engine's four-mode view", "[joint]") {
    const Shape s{3, 2, 5, 7};
    const Ensemble e = engine::random_orthonormal_ensemble(2, s, 1, 9);
    REQUIRE(e.joint());
    CHECK(e.mode[0].size() == 2 * 9);
    CHECK(e.mode[1].size() == 2 * 4);
    CHECK(e.mode[2].size() == 2 * 35 * 9);
    CHECK(e.mode[3].empty());
    CHECK(e.core_size() == 3 * 2 * 9);
    const engine::ModeDims d = engine::mode_dims(e);
    CHECK(d.rows[2] == 35);
    CHECK(d.atoms[2] == 9);
    CHECK(d.rows[3] == 1);
    CHECK(d.atoms[3] == 1);
    CHECK(d.data_size() == s.size());
    CHECK(d.core_size() == e.core_size());
    CHECK(engine::orthonormality_error(e) < 1e-6);
    // Modes 1 and 2 are those of the separable ensemble of the same seed.
    const Ensemble sep = engine::random_orthonormal_ensemble(2, s, 1);
    CHECK(sep.mode[0] == e.mode[0]);
    CHECK(sep.mode[1] == e.mode[1]);
}

TEST_CASE("joint kind: native projection and reconstruction match the reference", "[joint]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    struct Case {
        Shape s;
        uint32_t r;
    };
    // r = 1, r = nL nV (square J), odd sizes, the unfused patch modes (17 x 16 > 256).
    const Case cases[] = {{{3, 2, 5, 7}, 9}, {{4, 4, 9, 6}, 54}, {{5, 1, 17, 3}, 1}, {{10, 10, 7, 9}, 20},
                          {{17, 16, 3, 2}, 4}, {{1, 1, 4, 1}, 2}};
    auto nat = engine::make_native_kernels(3);
    auto ref = engine::make_reference_kernels();
    uint32_t i = 0;
    for (const Case& c : cases) {
        const Shape& s = c.s;
        const uint32_t K = 1 + (i++ % 3), P = 3;
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i, c.r);
        const uint64_t N = s.size(), C = e.core_size();
        engine::Rng rng(seed ^ i);
        std::vector<float> X(P * N);
        for (auto& v : X) v = float(rng.normal());
        nat->set_ensemble(e);
        ref->set_ensemble(e);
        INFO("shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " r " << c.r << " K " << K);
        std::vector<float> Sn(P * K * C), Sr(Sn.size());
        nat->project(X.data(), P, Sn.data());
        ref->project(X.data(), P, Sr.data());
        CHECK(test::max_rel(Sn, Sr) <= 1e-5);
        std::vector<uint8_t> dict(P);
        for (uint32_t p = 0; p < P; ++p) dict[p] = uint8_t(rng.next() % K);
        std::vector<float> Sp(P * C);
        for (uint32_t p = 0; p < P; ++p)
            std::copy(Sr.begin() + (p * K + dict[p]) * C, Sr.begin() + (p * K + dict[p] + 1) * C, Sp.begin() + p * C);
        std::vector<float> Xn(X.size()), Xr(X.size());
        nat->reconstruct(Sp.data(), dict.data(), P, Xn.data());
        ref->reconstruct(Sp.data(), dict.data(), P, Xr.data());
        CHECK(test::max_rel(Xn, Xr) <= 1e-5);
        if (c.r == s.nL * s.nV) {
            CHECK(test::max_rel(Xn, X) <= 1e-4);  // square J: a full orthonormal basis
        } else {
            // X~ = D D^T X is the projection onto the joint subspace: projecting it again gives the same core.
            std::vector<float> S2(P * K * C);
            ref->project(Xr.data(), P, S2.data());
            std::vector<float> a(C * P), b(C * P);
            for (uint32_t p = 0; p < P; ++p)
                for (uint64_t q = 0; q < C; ++q) {
                    a[p * C + q] = S2[(p * K + dict[p]) * C + q];
                    b[p * C + q] = Sp[p * C + q];
                }
            CHECK(test::max_rel(a, b) <= 1e-4);
        }
    }
}

TEST_CASE("joint kind: native encode matches the reference (energy and Gram, early stop on and off)", "[joint]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const std::vector<test::JointCase> cases = {{{3, 2, 5, 7}, 12}, {{4, 4, 9, 6}, 30}, {{2, 3, 13, 11}, 143}, {{17, 16, 2, 3}, 3}};
    auto nat = engine::make_native_kernels(2);
    auto ref = engine::make_reference_kernels();
    uint32_t fragile = 0, total = 0;
    test::joint_encode_sweep({nat.get()}, {"native"}, *ref, cases, seed, 7, 12, [](uint32_t i) { return 1 + i; },
                             test::sparse_points, fragile, total);
    CHECK(fragile * 10 <= total);
}

TEST_CASE("joint kind: the energy and Gram errors equal the true reconstruction error", "[joint]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const Shape s{4, 3, 6, 5};
    const Ensemble e = engine::random_orthonormal_ensemble(3, s, seed, 11);
    auto nat = engine::make_native_kernels(2);
    nat->set_ensemble(e);
    // Data with energy outside the joint subspace: the error must count it (||X||^2 from the data).
    engine::Rng rng(seed + 5);
    const uint32_t P = 6;
    std::vector<float> X(P * s.size());
    for (auto& v : X) v = float(rng.normal());
    for (int model = 0; model < 2; ++model) {
        engine::EncodeParams prm;
        prm.tau = 40;
        prm.epsilon = 0;
        prm.early_stop = false;
        prm.keep_all = true;
        prm.error_model = model ? ErrorModel::Gram : ErrorModel::Energy;
        std::vector<engine::PointCode> g(P);
        nat->encode(X.data(), P, prm, g.data());
        for (uint32_t p = 0; p < P; ++p)
            for (uint32_t k = 0; k < e.K; ++k) {
                const double t = true_error(*nat, e, X.data() + p * s.size(), g[p].all_locations[k], g[p].all_values[k],
                                            uint8_t(k));
                INFO("model " << model << " point " << p << " dictionary " << k);
                CHECK(g[p].dict_error[k] == Approx(t).epsilon(1e-4));
                CHECK(t > 0.5);  // r = 11 of 30 pairs: most of a white point's energy is outside
            }
    }
}

TEST_CASE("joint kind: planted sparse joint data are recovered (membership, locations, values)", "[joint]") {
    const Shape s{4, 3, 8, 8};
    const uint32_t K = 4, P = 16, r = 24;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, 99, r);
    std::vector<uint8_t> planted;
    std::vector<float> flat;
    const auto X = test::sparse_points(e, P, 6, 1e-4, 5, &planted, &flat);
    const uint64_t C = e.core_size();
    std::vector<std::vector<float>> core(P);
    for (uint32_t p = 0; p < P; ++p) core[p].assign(flat.begin() + p * C, flat.begin() + (p + 1) * C);
    for (int which = 0; which < 2; ++which) {
        auto kernels = which ? engine::make_reference_kernels() : engine::make_native_kernels(2);
        kernels->set_ensemble(e);
        engine::EncodeParams prm;
        prm.tau = 40;
        prm.epsilon = 1e-6f;
        std::vector<engine::PointCode> g(P);
        kernels->encode(X.data(), P, prm, g.data());
        for (uint32_t p = 0; p < P; ++p) {
            INFO(kernels->name() << " point " << p);
            CHECK(g[p].membership == planted[p]);
            CHECK(g[p].reached);
            uint32_t nonzero = 0;
            for (float v : core[p]) nonzero += v != 0;
            // Early stop may leave out a planted coefficient smaller than epsilon allows (|s| ~ 0.03).
            CHECK(g[p].locations.size() <= nonzero);
            CHECK(g[p].locations.size() + 1 >= nonzero);
            for (size_t z = 0; z < g[p].locations.size(); ++z) {
                CHECK(core[p][g[p].locations[z]] != 0.f);
                CHECK(g[p].values[z] == Approx(core[p][g[p].locations[z]]).margin(2e-3));
            }
        }
    }
}

TEST_CASE("joint kind: check_ensemble and tau bounds refuse what does not fit", "[joint]") {
    const Shape s{2, 2, 3, 3};
    auto nat = engine::make_native_kernels(2);
    Ensemble e = engine::random_orthonormal_ensemble(2, s, 1, 4);
    nat->set_ensemble(e);
    std::vector<float> X(s.size(), 1.f);
    engine::PointCode pc;
    engine::EncodeParams prm;
    prm.tau = 17;  // core 2 * 2 * 4 = 16
    CHECK_THROWS_WITH(nat->encode(X.data(), 1, prm, &pc), Catch::Contains("tau = 17") && Catch::Contains("m1*m2*r"));
    prm.tau = 16;
    CHECK_NOTHROW(nat->encode(X.data(), 1, prm, &pc));
    Ensemble big = e;
    big.joint_rank = 10;  // > nL nV = 9
    CHECK_THROWS_WITH(nat->set_ensemble(big), Catch::Contains("joint rank 10") && Catch::Contains("9"));
    Ensemble sized = e;
    sized.mode[2].pop_back();
    CHECK_THROWS_WITH(nat->set_ensemble(sized), Catch::Contains("mode 3") && Catch::Contains("K*nL*nV*r"));
    Ensemble extra = e;
    extra.mode[3].assign(18, 0.f);
    CHECK_THROWS_WITH(nat->set_ensemble(extra), Catch::Contains("mode 4"));
    Ensemble skew = e;
    for (uint32_t i = 0; i < 9; ++i) skew.mode[2][9 + i] = skew.mode[2][i];  // column 1 = column 0
    CHECK_THROWS_WITH(engine::make_reference_kernels()->set_ensemble(skew), Catch::Contains("J^T J"));
}

TEST_CASE("joint kind: Vulkan training takes it, and the automatic choice is the same as for separable work", "[joint]") {
    // The Vulkan training of the joint kind against native: tests/train/test_vulkan_joint_train.cpp.
    const Ensemble e = engine::random_orthonormal_ensemble(2, Shape{2, 2, 3, 3}, 1, 4);
    auto vt = engine::make_vulkan_train_backend(test::context());
    CHECK_NOTHROW(vt->set_ensemble(e));
    unsetenv("BTFZ_DEVICE");
    engine::Backend automatic("", 0);
    CHECK(automatic.reason().find("joint") == std::string::npos);
    engine::Backend chosen("0", 0);  // an explicit Vulkan device is honoured
    CHECK(!chosen.is_native());
    CHECK_NOTHROW(chosen.make_train_backend()->set_ensemble(e));
}
