// Shared helpers of the engine tests: one Vulkan context per test binary (with validation when
// installed), random ensembles and sparse-plus-noise data points.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "btfz/engine/context.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/kernels.hpp"

namespace btfz::test {

// n random texel queries of a w x h material with nL x nV sampled directions (x, y, light, view
// drawn in that order); with `directions` also a light and a view direction each (theta in
// [0, 1.5), phi in [-3.14, 3.14)) for Eq. 1.
inline std::vector<engine::TexelQuery> random_queries(engine::Rng& rng, size_t n, uint32_t w, uint32_t h, uint32_t nL,
                                                      uint32_t nV, bool directions) {
    std::vector<engine::TexelQuery> q(n);
    for (auto& t : q) {
        t.x = uint32_t(rng.next() % w);
        t.y = uint32_t(rng.next() % h);
        t.light = uint32_t(rng.next() % nL);
        t.view = uint32_t(rng.next() % nV);
        if (!directions) continue;
        t.light_dir = {float(rng.uniform() * 1.5), float(rng.uniform() * 6.28 - 3.14)};
        t.view_dir = {float(rng.uniform() * 1.5), float(rng.uniform() * 6.28 - 3.14)};
    }
    return q;
}

// Any Khronos validation error during a test fails that test's process (ctest runs one test case
// per process), whether or not the test checks the count itself.
inline engine::Context& context() {
    static std::unique_ptr<engine::Context> ctx = [] {
        setenv("BTFZ_VALIDATION", "1", 0);
        auto c = std::make_unique<engine::Context>();
        std::atexit([] {
            const uint32_t n = ctx->validation_errors();
            if (n != 0) {
                std::fprintf(stderr, "btfz tests: %u Vulkan validation error(s); failing\n", n);
                std::fflush(stderr);
                std::_Exit(1);
            }
        });
        return c;
    }();
    return *ctx;
}

// count data points, each the reconstruction of `nnz` random coefficients (of a core of
// e.core_size(): N separable, m1 m2 r joint) on a random dictionary of `e` plus Gaussian noise of
// standard deviation `noise`. dict_of[p] receives the planted dictionary, core the planted cores
// (count x core_size, point after point).
inline std::vector<float> sparse_points(const Ensemble& e, uint32_t count, uint32_t nnz, double noise,
                                        uint64_t seed, std::vector<uint8_t>* dict_of = nullptr,
                                        std::vector<float>* core = nullptr) {
    const uint64_t N = e.shape.size(), C = e.core_size();
    engine::Rng rng(seed);
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(e);
    std::vector<float> S(count * C, 0.f), X(count * N);
    std::vector<uint8_t> dict(count);
    for (uint32_t p = 0; p < count; ++p) {
        dict[p] = uint8_t(rng.next() % e.K);
        for (uint32_t z = 0; z < nnz; ++z) S[p * C + rng.next() % C] = float(rng.normal() * (1.0 + 4.0 * rng.uniform()));
    }
    ref->reconstruct(S.data(), dict.data(), count, X.data());
    for (auto& v : X) v += float(noise * rng.normal());
    if (dict_of) *dict_of = dict;
    if (core) *core = S;
    return X;
}

// Largest |a - b| relative to max |b|, and the relative Frobenius error ||a - b|| / ||b||.
inline double max_rel(const std::vector<float>& a, const std::vector<float>& b) {
    double scale = 0, worst = 0;
    for (float v : b) scale = std::max(scale, double(std::fabs(v)));
    for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::fabs(double(a[i]) - b[i]) / scale);
    return worst;
}
inline double rel_error(const std::vector<float>& a, const std::vector<float>& b) {
    double num = 0, den = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        num += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
        den += double(b[i]) * b[i];
    }
    return std::sqrt(num / std::max(den, 1e-300));
}

}  // namespace btfz::test
