// Projection and reconstruction on Vulkan against the C++ reference, fresh random inputs.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <random>

#include "engine_fixture.hpp"

using namespace btfz;


TEST_CASE("projection matches the reference on shapes that are not workgroup multiples") {
    const Shape shapes[] = {{3, 2, 5, 7}, {4, 4, 9, 6}, {2, 3, 13, 11}, {5, 1, 17, 3}, {10, 10, 7, 9}};
    std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    INFO("seed " << seed);
    auto& ctx = test::context();
    auto gpu = engine::make_vulkan_kernels(ctx);
    auto ref = engine::make_reference_kernels();
    uint32_t i = 0;
    for (const Shape& s : shapes) {
        const uint32_t K = 1 + (i++ % 4), P = 3;
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i);
        engine::Rng rng(seed ^ i);
        std::vector<float> X(P * s.size());
        for (auto& v : X) v = float(rng.normal());
        gpu->set_ensemble(e);
        ref->set_ensemble(e);
        std::vector<float> Sg(P * K * s.size()), Sr(Sg.size());
        gpu->project(X.data(), P, Sg.data());
        ref->project(X.data(), P, Sr.data());
        INFO("shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " K " << K);
        CHECK(test::max_rel(Sg, Sr) <= 1e-4);
        CHECK(test::rel_error(Sg, Sr) <= 1e-5);

        // Reconstruction with per-point dictionaries, and the round trip X -> S -> X.
        std::vector<uint8_t> dict(P);
        for (uint32_t p = 0; p < P; ++p) dict[p] = uint8_t(rng.next() % K);
        std::vector<float> Sp(P * s.size());
        for (uint32_t p = 0; p < P; ++p)
            std::copy(Sr.begin() + (p * K + dict[p]) * s.size(), Sr.begin() + (p * K + dict[p] + 1) * s.size(),
                      Sp.begin() + p * s.size());
        std::vector<float> Xg(X.size()), Xr(X.size());
        gpu->reconstruct(Sp.data(), dict.data(), P, Xg.data());
        ref->reconstruct(Sp.data(), dict.data(), P, Xr.data());
        CHECK(test::max_rel(Xg, Xr) <= 1e-4);
        CHECK(test::rel_error(Xr, X) <= 1e-5);
    }
    CHECK(ctx.validation_errors() == 0);
}

TEST_CASE("projection runs in chunks when a batch exceeds one storage binding") {
    // 10x10x40x40 floats = 640 KB per tensor; 300 points x K = 2 exceed 128 MiB per binding on
    // lavapipe, so the kernel must cut the batch. Compare a few points against the reference.
    const Shape s{10, 10, 40, 40};
    const uint32_t K = 2, P = 120;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, 7);
    engine::Rng rng(11);
    std::vector<float> X(P * s.size());
    for (auto& v : X) v = float(rng.normal());
    auto gpu = engine::make_vulkan_kernels(test::context());
    gpu->set_ensemble(e);
    std::vector<float> S(uint64_t(P) * K * s.size());
    gpu->project(X.data(), P, S.data());
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(e);
    std::vector<float> Sr(K * s.size());
    for (uint32_t p : {0u, 57u, 119u}) {
        ref->project(X.data() + p * s.size(), 1, Sr.data());
        std::vector<float> Sg(S.begin() + p * K * s.size(), S.begin() + (p + 1) * K * s.size());
        CHECK(test::max_rel(Sg, Sr) <= 1e-4);
    }
}

TEST_CASE("orthonormalize completes a rank-deficient matrix to an orthonormal one") {
    const uint32_t n = 7;
    std::vector<double> U(n * n, 0.0);
    for (uint32_t c = 0; c < n; ++c) U[c * n + (c % 2)] = 1.0 + c;  // only two independent columns
    engine::orthonormalize(U.data(), n);
    for (uint32_t a = 0; a < n; ++a)
        for (uint32_t b = 0; b < n; ++b) {
            double d = 0;
            for (uint32_t r = 0; r < n; ++r) d += U[a * n + r] * U[b * n + r];
            CHECK(d == Approx(a == b ? 1.0 : 0.0).margin(1e-12));
        }
}

TEST_CASE("tests run under the Khronos validation layer where it is installed") {
    const bool installed = std::ifstream("/usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json").good();
    if (!installed) {
        WARN("skipped: the validation layer is not installed (Debian: vulkan-validationlayers)");
        return;
    }
    CHECK(test::context().validation_enabled());
}
