// Random compressed materials for decoder tests: random orthonormal ensembles and random sparse
// coefficients (ordered by decreasing |value|), random directions and normalisation.
#pragma once

#include <algorithm>
#include <cmath>
#include <set>

#include "btfz/engine/ensemble.hpp"
#include "btfz/half.hpp"
#include "btfz/model.hpp"

namespace btfz::test {

inline Material random_material(uint32_t width, uint32_t height, uint32_t m1, uint32_t m2, uint32_t nL,
                                uint32_t nV, uint32_t K, uint32_t tau, uint64_t seed, const char* names = "YUV") {
    engine::Rng rng(seed);
    Material m;
    m.width = width;
    m.height = height;
    m.m1 = m1;
    m.m2 = m2;
    m.K = K;
    auto dirs = [&rng](uint32_t n) {
        std::vector<Direction> d(n);
        for (auto& x : d) {
            x.theta = float(rng.uniform() * 1.4);
            x.phi = float((rng.uniform() * 2 - 1) * 3.14159);
        }
        return d;
    };
    m.lights = dirs(nL);
    m.views = dirs(nV);
    const uint64_t J = uint64_t(nL) * nV;
    m.pre.mean.resize(J);
    m.pre.stddev.resize(J);
    for (uint64_t j = 0; j < J; ++j) {
        m.pre.mean[j] = float(-2.0 + rng.uniform());
        m.pre.stddev[j] = float(0.2 + 0.3 * rng.uniform());
    }
    const Shape s = m.shape();
    const uint32_t P = m.patch_count();
    for (const char* n = names; *n; ++n) {
        SparseChannel c;
        c.name = *n;
        c.tau = tau;
        c.epsilon = 1e-5f;
        c.ensemble = engine::random_orthonormal_ensemble(K, s, rng.next());
        // The file stores fp16 dictionaries; keep the model consistent with what a reader sees.
        for (auto& mode : c.ensemble.mode)
            for (auto& v : mode) v = half_to_float(float_to_half(v));
        for (uint32_t p = 0; p < P; ++p) {
            c.membership.push_back(uint8_t(rng.next() % K));
            const uint32_t cnt = uint32_t(rng.next() % (tau + 1));
            c.counts.push_back(uint16_t(cnt));
            std::set<uint32_t> locs;
            while (locs.size() < cnt) locs.insert(uint32_t(rng.next() % s.size()));
            std::vector<std::pair<float, uint32_t>> coef;
            for (uint32_t l : locs) coef.push_back({half_to_float(float_to_half(float(rng.normal() * 3))), l});
            std::sort(coef.begin(), coef.end(), [](auto& a, auto& b) {
                return std::fabs(a.first) > std::fabs(b.first) ||
                       (std::fabs(a.first) == std::fabs(b.first) && a.second < b.second);
            });
            for (auto& cv : coef) {
                c.locations.push_back(cv.second);
                c.values.push_back(float_to_half(cv.first));
            }
        }
        m.channels.push_back(std::move(c));
    }
    m.writer = "btfz tests";
    return m;
}

}  // namespace btfz::test
