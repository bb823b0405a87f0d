// Test helpers for joint angular dictionaries (spec section 6.9): random joint ensembles and
// materials whose locations index the m1 x m2 x r core.
#pragma once

#include "support.hpp"

namespace btfz::test {

// The small joint material both joint test files use: 9 x 7 texels in 3 x 3 patches (3 x 3
// patches, tiles of 2 x 2: 4 tiles), 3 lights x 2 views (A = 6), K = 2, tau 6.
inline Params small_joint_params() {
    Params p;
    p.width = 9; p.height = 7; p.m1 = 3; p.m2 = 3; p.nL = 3; p.nV = 2; p.K = 2; p.tau = 6;
    return p;
}
inline WriteOptions small_joint_options(StreamEncoding s, bool compress) {
    WriteOptions o;
    o.tile_patches_x = 2;
    o.tile_patches_y = 2;
    o.streams = s;
    o.compress = compress;
    return o;
}
// The header's minor version (spec 3, offset 14) and a little-endian u32 of a file image.
inline uint16_t minor_of(const std::vector<uint8_t>& f) { return uint16_t(f[14] | f[15] << 8); }
inline uint32_t u32_at(const std::vector<uint8_t>& f, uint64_t o) {
    return uint32_t(f[o]) | uint32_t(f[o + 1]) << 8 | uint32_t(f[o + 2]) << 16 | uint32_t(f[o + 3]) << 24;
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
