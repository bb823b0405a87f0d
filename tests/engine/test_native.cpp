// The native CPU backend (BLAS mode products, threaded selection) against the C++ reference, on
// fresh random inputs, and its independence of the thread count.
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
}  // namespace

TEST_CASE("native projection and reconstruction match the reference (fused and unfused patch modes)", "[native]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    // 17 x 16 > 256 takes the unfused path for modes 1 and 2; 1-sized modes and odd sizes elsewhere.
    const Shape shapes[] = {{3, 2, 5, 7}, {4, 4, 9, 6}, {5, 1, 17, 3}, {10, 10, 7, 9}, {17, 16, 3, 2}, {1, 1, 4, 1}};
    auto nat = engine::make_native_kernels(3);
    auto ref = engine::make_reference_kernels();
    uint32_t i = 0;
    for (const Shape& s : shapes) {
        const uint32_t K = 1 + (i++ % 4), P = 3;
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i);
        engine::Rng rng(seed ^ i);
        std::vector<float> X(P * s.size());
        for (auto& v : X) v = float(rng.normal());
        nat->set_ensemble(e);
        ref->set_ensemble(e);
        std::vector<float> Sn(P * K * s.size()), Sr(Sn.size());
        nat->project(X.data(), P, Sn.data());
        ref->project(X.data(), P, Sr.data());
        INFO("shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " K " << K);
        CHECK(test::max_rel(Sn, Sr) <= 1e-5);
        std::vector<uint8_t> dict(P);
        for (uint32_t p = 0; p < P; ++p) dict[p] = uint8_t(rng.next() % K);
        std::vector<float> Sp(P * s.size());
        for (uint32_t p = 0; p < P; ++p)
            std::copy(Sr.begin() + (p * K + dict[p]) * s.size(), Sr.begin() + (p * K + dict[p] + 1) * s.size(),
                      Sp.begin() + p * s.size());
        std::vector<float> Xn(X.size()), Xr(X.size());
        nat->reconstruct(Sp.data(), dict.data(), P, Xn.data());
        ref->reconstruct(Sp.data(), dict.data(), P, Xr.data());
        CHECK(test::max_rel(Xn, Xr) <= 1e-5);
        CHECK(test::max_rel(Xn, X) <= 1e-4);  // round trip through an orthonormal basis
    }
    std::vector<uint8_t> bad{9};
    std::vector<float> S(shapes[5].size()), X(shapes[5].size());
    CHECK_THROWS_WITH(nat->reconstruct(S.data(), bad.data(), 1, X.data()), Catch::Contains("dictionary 9"));
}

TEST_CASE("native encode (Algorithm 2) matches the reference: energy and Gram errors, early stop on and off",
          "[native]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const Shape shapes[] = {{3, 2, 5, 7}, {4, 4, 9, 6}, {2, 3, 13, 11}, {17, 16, 2, 3}};
    auto nat = engine::make_native_kernels(2);
    auto ref = engine::make_reference_kernels();
    uint32_t fragile = 0, total = 0, i = 0;
    for (const Shape& s : shapes) {
        ++i;
        const uint32_t K = 2 + i, P = 7;
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i);
        nat->set_ensemble(e);
        ref->set_ensemble(e);
        const auto X = test::sparse_points(e, P, 12, 0.02, seed ^ (i * 77));
        for (int model = 0; model < 2; ++model)
            for (int stop = 0; stop < 2; ++stop) {
                engine::EncodeParams prm;
                prm.tau = 1 + uint32_t(s.size() / 7) % 200 + i * 3;
                prm.epsilon = 5e-4f;
                prm.early_stop = stop != 0;
                prm.error_model = model ? ErrorModel::Gram : ErrorModel::Energy;
                prm.keep_all = stop == 0;
                std::vector<engine::PointCode> g(P), r(P);
                nat->encode(X.data(), P, prm, g.data());
                ref->encode(X.data(), P, prm, r.data());
                INFO("shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " tau " << prm.tau
                              << " model " << model << " stop " << stop);
                for (uint32_t p = 0; p < P; ++p) {
                    double energy = 0;
                    for (uint64_t q = 0; q < s.size(); ++q) energy += double(X[p * s.size() + q]) * X[p * s.size() + q];
                    test::compare(g[p], r[p], prm.epsilon, energy / double(s.size()), fragile);
                    if (prm.keep_all) {
                        REQUIRE(g[p].all_locations.size() == K);
                        for (uint32_t k = 0; k < K; ++k) CHECK(g[p].all_locations[k].size() == g[p].dict_count[k]);
                        CHECK(g[p].all_locations[g[p].membership] == g[p].locations);
                    }
                    ++total;
                }
            }
    }
    CHECK(fragile * 20 <= total);
}

TEST_CASE("native selection breaks exact ties by the lower location and finds planted memberships", "[native]") {
    auto nat = engine::make_native_kernels(2);
    {
        const Shape s{3, 3, 4, 5};
        nat->set_ensemble(engine::random_orthonormal_ensemble(2, s, 3));
        std::vector<float> X(s.size(), 0.f);
        engine::EncodeParams prm;
        prm.tau = 17;
        prm.early_stop = false;
        engine::PointCode pc;
        nat->encode(X.data(), 1, prm, &pc);
        REQUIRE(pc.locations.size() == 17);
        for (uint32_t z = 0; z < 17; ++z) CHECK(pc.locations[z] == z);
        CHECK(pc.membership == 0);  // equal counts and errors: the lowest index
    }
    const Shape s{4, 3, 8, 8};
    const uint32_t K = 4, P = 16;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, 99);
    std::vector<uint8_t> planted;
    const auto X = test::sparse_points(e, P, 6, 1e-3, 5, &planted);
    nat->set_ensemble(e);
    engine::EncodeParams prm;
    prm.tau = 40;
    prm.epsilon = 1e-5f;
    std::vector<engine::PointCode> g(P);
    nat->encode(X.data(), P, prm, g.data());
    for (uint32_t p = 0; p < P; ++p) {
        CHECK(g[p].membership == planted[p]);
        CHECK(g[p].reached);
        CHECK(g[p].locations.size() <= 8);
        for (size_t z = 1; z < g[p].values.size(); ++z) CHECK(std::fabs(g[p].values[z - 1]) >= std::fabs(g[p].values[z]));
    }
}

TEST_CASE("native results do not depend on the number of threads", "[native]") {
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const Shape s{5, 4, 11, 9};
    const uint32_t K = 5, P = 6;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed);
    const auto X = test::sparse_points(e, P, 20, 0.05, seed + 1);
    engine::EncodeParams prm;
    prm.tau = 60;
    prm.epsilon = 1e-4f;
    prm.error_model = ErrorModel::Gram;
    prm.keep_all = true;
    std::vector<std::vector<engine::PointCode>> out;
    for (uint32_t threads : {1u, 2u, 5u}) {
        auto k = engine::make_native_kernels(threads);
        k->set_ensemble(e);
        out.emplace_back(P);
        k->encode(X.data(), P, prm, out.back().data());
    }
    for (size_t r = 1; r < out.size(); ++r)
        for (uint32_t p = 0; p < P; ++p) {
            CHECK(out[r][p].membership == out[0][p].membership);
            CHECK(out[r][p].locations == out[0][p].locations);
            CHECK(out[r][p].values == out[0][p].values);
            CHECK(out[r][p].dict_error == out[0][p].dict_error);
            CHECK(out[r][p].all_values == out[0][p].all_values);
        }
}

TEST_CASE("native encode rejects what the other kernels reject", "[native]") {
    auto nat = engine::make_native_kernels(2);
    const Shape s{2, 2, 3, 3};
    nat->set_ensemble(engine::random_orthonormal_ensemble(2, s, 1));
    std::vector<float> X(s.size(), 1.f);
    engine::PointCode pc;
    engine::EncodeParams prm;
    prm.tau = 37;
    CHECK_THROWS_WITH(nat->encode(X.data(), 1, prm, &pc), Catch::Contains("tau = 37"));
    prm.tau = 4;
    X[5] = std::nanf("");
    CHECK_THROWS_WITH(nat->encode(X.data(), 1, prm, &pc), Catch::Contains("element 5 is NaN"));
    Ensemble bad = engine::random_orthonormal_ensemble(2, s, 1);
    bad.mode[2][3] = INFINITY;
    CHECK_THROWS_WITH(nat->set_ensemble(bad), Catch::Contains("NaN or Inf"));
}

TEST_CASE("backend choice: native by selector, Vulkan by index, native where Vulkan has only CPU devices", "[native]") {
    engine::Backend native("native");
    CHECK(native.is_native());
    CHECK(native.name().find("native") == 0);
    CHECK(native.make_kernels()->name().find("native") == 0);
    engine::Backend by_index("0");
    REQUIRE(!by_index.is_native());
    CHECK(by_index.make_kernels()->name().find("vulkan:") == 0);
    const auto list = engine::list_devices();
    bool gpu = false;
    for (const auto& d : list) gpu |= d.type == "discrete" || d.type == "integrated" || d.type == "virtual";
    unsetenv("BTFZ_DEVICE");
    engine::Backend automatic;
    CHECK(automatic.is_native() == !gpu);
    INFO(automatic.reason());
    CHECK(!automatic.reason().empty());
    CHECK_THROWS_WITH(engine::Backend("no-such-device-name"), Catch::Contains("no-such-device-name"));
}

TEST_CASE("native sgemm ceiling is measured and checked", "[native]") {
    const double g = engine::native_gemm_gflops(1);
    INFO("native sgemm " << g << " GFLOP/s on one thread");
    CHECK(g > 1.0);  // any BLAS beats 1 GFLOP/s; a wrong product throws instead
}
