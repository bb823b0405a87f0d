// Test helpers: deterministic random materials and ensembles that satisfy the spec's rules.
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>
#include <string>

#include <catch2/catch.hpp>

#include "btfz/container.hpp"
#include "btfz/format.hpp"
#include "btfz/layout.hpp"
#include "btfz/half.hpp"
#include "btfz/validate.hpp"

namespace btfz::test {

// n x cols (cols <= n) with orthonormal columns (Gram-Schmidt of a random matrix), column-major,
// stored as the file stores it: fp16-representable values.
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

// Random orthonormal n x n matrix, column-major.
inline std::vector<float> orthonormal(uint32_t n, std::mt19937& rng) { return orthonormal_columns(n, n, rng); }

inline Ensemble random_ensemble(const Shape& s, uint32_t K, std::mt19937& rng) {
    Ensemble e;
    e.K = K;
    e.shape = s;
    for (int j = 0; j < 4; ++j)
        for (uint32_t k = 0; k < K; ++k) {
            const auto U = orthonormal(s.dim(j), rng);
            e.mode[j].insert(e.mode[j].end(), U.begin(), U.end());
        }
    return e;
}

inline std::vector<Direction> ring_directions(uint32_t n) {
    std::vector<Direction> d(n);
    for (uint32_t i = 0; i < n; ++i) {
        d[i].theta = i == 0 ? 0.f : 0.2f + 1.2f * float(i) / float(n);
        d[i].phi = 2.4f * float(i);
        d[i].phi = std::fmod(d[i].phi, 6.28f);
    }
    return d;
}

struct Params {
    uint32_t width = 23, height = 17, m1 = 4, m2 = 3, nL = 5, nV = 4, K = 3;
    std::string channels = "YUV";
    uint32_t tau = 12;
    bool normalize = true;
    bool full = false;  // every patch keeps exactly tau coefficients
};

inline Material random_material(const Params& p, uint32_t seed) {
    std::mt19937 rng(seed);
    Material m;
    m.width = p.width; m.height = p.height; m.m1 = p.m1; m.m2 = p.m2;
    m.lights = ring_directions(p.nL);
    m.views = ring_directions(p.nV);
    m.K = p.K;
    m.pre.normalize = p.normalize;
    if (p.normalize) {
        std::uniform_real_distribution<float> u(0.5f, 2.f);
        for (uint32_t j = 0; j < p.nL * p.nV; ++j) { m.pre.mean.push_back(u(rng) - 1.f); m.pre.stddev.push_back(u(rng)); }
    }
    m.writer = "btfz test";
    m.settings = "{\"seed\": " + std::to_string(seed) + "}";
    const Shape s = m.shape();
    std::uniform_int_distribution<uint32_t> loc(0, uint32_t(s.size() - 1));
    std::normal_distribution<float> val(0.f, 1.f);
    for (char name : p.channels) {
        SparseChannel ch;
        ch.name = name;
        ch.tau = p.tau;
        ch.epsilon = 1e-5f;
        ch.ensemble = random_ensemble(s, p.K, rng);
        for (uint32_t q = 0; q < m.patch_count(); ++q) {
            ch.membership.push_back(uint8_t(rng() % p.K));
            const uint32_t n = p.full ? p.tau : uint32_t(rng() % (p.tau + 1));
            ch.counts.push_back(uint16_t(n));
            std::set<uint32_t> used;
            std::vector<uint16_t> vals;
            while (used.size() < n) used.insert(loc(rng));
            for (uint32_t i = 0; i < n; ++i) vals.push_back(float_to_half(val(rng)));
            std::sort(vals.begin(), vals.end(), [](uint16_t a, uint16_t b) { return (a & 0x7fff) > (b & 0x7fff); });
            std::vector<uint32_t> locs(used.begin(), used.end());
            std::shuffle(locs.begin(), locs.end(), rng);
            // Equal magnitudes by ascending location: the canonical order that the layered
            // encoding (spec 6.8) gives back, so both encodings round-trip these materials exactly.
            for (uint32_t a = 0, b = 0; a < n; a = b) {
                for (b = a + 1; b < n && (vals[b] & 0x7fff) == (vals[a] & 0x7fff); ++b) {}
                std::sort(locs.begin() + a, locs.begin() + b);
            }
            ch.locations.insert(ch.locations.end(), locs.begin(), locs.end());
            ch.values.insert(ch.values.end(), vals.begin(), vals.end());
        }
        m.channels.push_back(std::move(ch));
    }
    return m;
}

inline EnsembleSet ensemble_of(const Material& m) {
    EnsembleSet e;
    for (const auto& ch : m.channels) e.channels.push_back(EnsembleChannel{ch.name, ch.tau, ch.epsilon, ch.ensemble});
    e.training_json = "{\"patches\": 2880}";
    return e;
}

inline std::string temp_dir(const std::string& name) {
    const std::filesystem::path d = std::filesystem::path(BTFZ_BINARY_DIR) / "test-tmp" / name;
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d.string();
}

// The id of the first issue that is not a warning (0: none), and its offset.
inline int first_error(const std::vector<uint8_t>& f, int64_t* offset = nullptr, const std::string& dir = "") {
    const ValidationResult r = validate_memory(f.data(), f.size(), {}, dir);
    for (const auto& m : r.messages)
        if (m.severity != Severity::Warning) {
            if (offset) *offset = m.offset;
            return m.id;
        }
    return 0;
}

// The index of the first chunk of `type` in c (of `channel` too, unless kNoChannel).
inline size_t index_of(const std::vector<RawChunk>& c, uint32_t type, uint8_t channel = layout::kNoChannel) {
    for (size_t i = 0; i < c.size(); ++i)
        if (c[i].type == type && (channel == layout::kNoChannel || c[i].channel == channel)) return i;
    FAIL("no chunk");
    return 0;
}

// The payload offset recorded in index entry i of the file f (spec 5.1).
inline uint64_t payload_offset(const std::vector<uint8_t>& f, size_t i) {
    const uint64_t e = 64 + 40 * uint64_t(i) + layout::entry::offset;
    uint64_t o = 0;
    for (int b = 0; b < 8; ++b) o |= uint64_t(f[e + b]) << (8 * b);
    return o;
}

}  // namespace btfz::test
