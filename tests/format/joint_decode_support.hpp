// Decoder-side test helpers for the joint angular dictionary kind (spec 6.9): turn any in-memory material into a
// joint one, and the direct sum the spec defines, written independently of the evaluator. Only
// model.hpp and half.hpp, so the engine's tests use it too.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "btfz/half.hpp"
#include "btfz/model.hpp"

namespace btfz::test {

// K matrices of rows x r with orthonormal columns (Gram-Schmidt in double), column-major, rounded to
// fp16 as a file stores them.
inline std::vector<float> random_joint_bases(uint32_t rows, uint32_t r, uint32_t K, std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    std::vector<float> out;
    for (uint32_t k = 0; k < K; ++k) {
        std::vector<double> a(size_t(rows) * r);
        for (auto& x : a) x = g(rng);
        for (uint32_t c = 0; c < r; ++c) {
            double* col = &a[size_t(c) * rows];
            for (int pass = 0; pass < 2; ++pass)
                for (uint32_t d = 0; d < c; ++d) {
                    const double* q = &a[size_t(d) * rows];
                    double dot = 0;
                    for (uint32_t i = 0; i < rows; ++i) dot += col[i] * q[i];
                    for (uint32_t i = 0; i < rows; ++i) col[i] -= dot * q[i];
                }
            double n = 0;
            for (uint32_t i = 0; i < rows; ++i) n += col[i] * col[i];
            n = std::sqrt(n);
            for (uint32_t i = 0; i < rows; ++i) col[i] /= n;
        }
        for (double x : a) out.push_back(half_to_float(float_to_half(float(x))));
    }
    return out;
}

// Makes every channel of m joint with rank r (1 <= r <= nL nV): mode 3 becomes K random A x r bases
// with orthonormal columns, mode 4 empty; each patch keeps min(count, m1 m2 r) of its values (still by
// decreasing |value|) at fresh distinct locations l1 + m1 (l2 + m2 l3) < m1 m2 r, equal magnitudes by
// ascending location (the canonical order of the layered encoding, spec 6.8); tau <= m1 m2 r.
inline void make_joint(Material& m, uint32_t r, uint64_t seed) {
    std::mt19937_64 rng(seed);
    const Shape s = m.shape();
    const uint32_t A = s.nL * s.nV, core = m.m1 * m.m2 * r;
    for (SparseChannel& ch : m.channels) {
        Ensemble& e = ch.ensemble;
        e.shape = s;
        e.joint_rank = r;
        e.mode[2] = random_joint_bases(A, r, e.K, rng);
        e.mode[3].clear();
        ch.tau = std::min(ch.tau, core);
        std::vector<uint32_t> locs;
        std::vector<uint16_t> vals;
        uint64_t q = 0;
        for (size_t p = 0; p < ch.counts.size(); ++p) {
            const uint32_t n = std::min<uint32_t>(std::min<uint32_t>(ch.counts[p], core), ch.tau);
            std::set<uint32_t> used;
            while (used.size() < n) used.insert(uint32_t(rng() % core));
            std::vector<uint32_t> l(used.begin(), used.end());
            std::shuffle(l.begin(), l.end(), rng);
            std::vector<uint16_t> v(ch.values.begin() + q, ch.values.begin() + q + n);
            for (uint32_t a = 0, b = 0; a < n; a = b) {
                for (b = a + 1; b < n && (v[b] & 0x7fff) == (v[a] & 0x7fff); ++b) {}
                std::sort(l.begin() + a, l.begin() + b);
            }
            locs.insert(locs.end(), l.begin(), l.end());
            vals.insert(vals.end(), v.begin(), v.end());
            q += ch.counts[p];
            ch.counts[p] = uint16_t(n);
        }
        ch.locations = std::move(locs);
        ch.values = std::move(vals);
    }
}

// Spec 6.9 reconstruction in double: sum over the patch's coefficients of
// s U1(k)[i1, l1] U2(k)[i2, l2] J(k)[l + nL v, l3], location = l1 + m1 (l2 + m2 l3).
inline double joint_direct_sum(const Material& m, size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) {
    const SparseChannel& ch = m.channels[c];
    const Ensemble& e = ch.ensemble;
    const uint32_t m1 = m.m1, m2 = m.m2, nL = uint32_t(m.lights.size()), nV = uint32_t(m.views.size());
    const uint32_t A = nL * nV, r = e.joint_rank;
    const uint32_t p = x / m1 + m.patches_x() * (y / m2), k = ch.membership[p];
    uint64_t first = 0;
    for (uint32_t i = 0; i < p; ++i) first += ch.counts[i];
    double sum = 0;
    for (uint64_t q = first; q < first + ch.counts[p]; ++q) {
        const uint32_t loc = ch.locations[q];
        const uint32_t l1 = loc % m1, l2 = loc / m1 % m2, l3 = loc / (m1 * m2);
        const double u1 = e.mode[0][size_t(k) * m1 * m1 + size_t(l1) * m1 + x % m1];
        const double u2 = e.mode[1][size_t(k) * m2 * m2 + size_t(l2) * m2 + y % m2];
        const double j = e.mode[2][(size_t(k) * r + l3) * A + l + nL * v];
        sum += double(half_to_float(ch.values[q])) * u1 * u2 * j;
    }
    return sum;
}

}  // namespace btfz::test
