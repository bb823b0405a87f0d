// Test helpers for joint angular dictionaries (spec section 6.9): random joint ensembles and
// materials whose locations index the m1 x m2 x r core.
#pragma once

#include "support.hpp"

namespace btfz::test {

// n x cols (cols <= n) with orthonormal columns (Gram-Schmidt), column-major, fp16-representable.
inline std::vector<float> orthonormal_columns(uint32_t n, uint32_t cols, std::mt19937& rng) {
    std::normal_distribution<double> g;
    std::vector<double> a(size_t(n) * cols);
    for (auto& x : a) x = g(rng);
    for (uint32_t c = 0; c < cols; ++c) {
        double* col = &a[size_t(c) * n];
        for (uint32_t d = 0; d < c; ++d) {
            const double* q = &a[size_t(d) * n];
            double dot = 0;
            for (uint32_t r = 0; r < n; ++r) dot += col[r] * q[r];
            for (uint32_t r = 0; r < n; ++r) col[r] -= dot * q[r];
        }
        double norm = 0;
        for (uint32_t r = 0; r < n; ++r) norm += col[r] * col[r];
        norm = std::sqrt(norm);
        for (uint32_t r = 0; r < n; ++r) col[r] /= norm;
    }
    std::vector<float> f(a.size());
    for (size_t i = 0; i < a.size(); ++i) f[i] = half_to_float(float_to_half(float(a[i])));
    return f;
}

// Joint kind of rank r: U1 m1 x m1, U2 m2 x m2, J (nL nV) x r; mode[3] empty.
inline Ensemble random_joint_ensemble(const Shape& s, uint32_t K, uint32_t r, std::mt19937& rng) {
    Ensemble e;
    e.K = K;
    e.shape = s;
    e.joint_rank = r;
    for (int j = 0; j < e.mode_count(); ++j)
        for (uint32_t k = 0; k < K; ++k) {
            const auto U = orthonormal_columns(e.rows(j), e.atoms(j), rng);
            e.mode[j].insert(e.mode[j].end(), U.begin(), U.end());
        }
    return e;
}

// random_material with joint dictionaries of rank r in every channel: the same metadata and
// streams, locations drawn below m1 m2 r (tau is clamped to that core size).
inline Material random_joint_material(Params p, uint32_t r, uint32_t seed) {
    const uint64_t core = uint64_t(p.m1) * p.m2 * r;
    p.tau = uint32_t(std::min<uint64_t>(p.tau, core));
    Material m = random_material(p, seed);
    std::mt19937 rng(seed * 7919u + r);
    std::uniform_int_distribution<uint32_t> loc(0, uint32_t(core - 1));
    for (SparseChannel& ch : m.channels) {
        ch.ensemble = random_joint_ensemble(m.shape(), m.K, r, rng);
        uint64_t q = 0;
        for (uint16_t n : ch.counts) {
            std::set<uint32_t> used;
            while (used.size() < n) used.insert(loc(rng));
            std::vector<uint32_t> locs(used.begin(), used.end());
            std::shuffle(locs.begin(), locs.end(), rng);
            // Equal magnitudes by ascending location (the layered canonical order, spec 6.8).
            for (uint32_t a = 0, b = 0; a < n; a = b) {
                for (b = a + 1; b < n && (ch.values[q + b] & 0x7fff) == (ch.values[q + a] & 0x7fff); ++b) {}
                std::sort(locs.begin() + a, locs.begin() + b);
            }
            std::copy(locs.begin(), locs.end(), ch.locations.begin() + long(q));
            q += n;
        }
    }
    return m;
}

}  // namespace btfz::test
