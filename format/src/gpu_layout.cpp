// Packs a material into the GPU upload layout of gpu_layout.hpp.
#include "btfz/gpu_layout.hpp"

#include <cstring>
#include <stdexcept>

#include "btfz/half.hpp"
#include "btfz/interp.hpp"

namespace btfz {

namespace {
uint32_t slot_of(char name) {
    switch (name) {
        case 'Y': case 'R': return 0;
        case 'U': case 'G': return 1;
        case 'V': case 'B': return 2;
        default: throw std::invalid_argument(std::string("GPU layout: unknown channel '") + name + "'");
    }
}
uint32_t float_bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}
}  // namespace

std::vector<uint32_t> pack_gpu_material(const Material& m) {
    std::vector<uint32_t> w(kGpuHeaderWords, 0u);
    const Shape s = m.shape();
    const uint32_t P = m.patch_count();
    w[kGpuMagic] = kGpuMagicValue;
    w[kGpuChannels] = uint32_t(m.channels.size());
    w[kGpuWidth] = m.width;
    w[kGpuHeight] = m.height;
    w[kGpuM1] = m.m1;
    w[kGpuM2] = m.m2;
    w[kGpuNL] = s.nL;
    w[kGpuNV] = s.nV;
    w[kGpuK] = m.K;
    w[kGpuPatchesX] = m.patches_x();
    bool present[3] = {false, false, false};
    for (const auto& c : m.channels) present[slot_of(c.name)] = true;
    w[kGpuFlags] = (m.pre.log ? BTFZ_GPU_FLAG_LOG : 0u) | (m.pre.yuv ? BTFZ_GPU_FLAG_YUV : 0u) |
                   (m.pre.normalize ? BTFZ_GPU_FLAG_NORMALIZE : 0u) |
                   (present[0] && present[1] && present[2] ? BTFZ_GPU_FLAG_RGB : 0u) |
                   (m.pre.ratio_chroma ? BTFZ_GPU_FLAG_RATIO : 0u);
    w[kGpuLogEpsilon] = float_bits(m.pre.log_epsilon);
    auto push_dirs = [&w](const std::vector<Direction>& d) {
        const uint32_t off = uint32_t(w.size());
        for (const Direction& x : d) {
            float v[3];
            direction_to_vector(x, v);
            for (float f : v) w.push_back(float_bits(f));
        }
        return off;
    };
    w[kGpuLights] = push_dirs(m.lights);
    w[kGpuViews] = push_dirs(m.views);
    const uint64_t J = uint64_t(s.nL) * s.nV;
    w[kGpuMean] = uint32_t(w.size());
    for (uint64_t j = 0; j < J; ++j) w.push_back(float_bits(m.pre.normalize ? m.pre.mean[j] : 0.f));
    w[kGpuStd] = uint32_t(w.size());
    for (uint64_t j = 0; j < J; ++j) w.push_back(float_bits(m.pre.normalize ? m.pre.stddev[j] : 1.f));

    auto push_halves = [&w](const std::vector<uint16_t>& h) {
        const uint32_t off = uint32_t(w.size());
        for (size_t i = 0; i < h.size(); i += 2)
            w.push_back(uint32_t(h[i]) | (i + 1 < h.size() ? uint32_t(h[i + 1]) << 16 : 0u));
        return off;
    };
    auto push_bytes = [&w](const std::vector<uint8_t>& b) {
        const uint32_t off = uint32_t(w.size());
        for (size_t i = 0; i < b.size(); i += 4) {
            uint32_t v = 0;
            for (size_t q = 0; q < 4 && i + q < b.size(); ++q) v |= uint32_t(b[i + q]) << (8 * q);
            w.push_back(v);
        }
        return off;
    };
    for (const auto& c : m.channels) {
        const uint32_t base = kGpuChannelBase + BTFZ_GPU_CHANNEL_STRIDE * slot_of(c.name);
        if (c.membership.size() != P || c.counts.size() != P)
            throw std::invalid_argument(std::string("GPU layout: channel ") + c.name + " has wrong patch count");
        // DICT (modes 1..4) or, for a joint channel, DICJ (modes 1, 2 and J of (nL nV) x r; mode[3]
        // is empty): the chunk's payload order (spec 6.3, 6.9).
        const Ensemble& e = c.ensemble;
        const uint64_t r = e.joint_rank, A = J;
        const uint64_t elems[4] = {uint64_t(s.m1) * s.m1, uint64_t(s.m2) * s.m2, r ? A * r : uint64_t(s.nL) * s.nL,
                                   r ? 0 : uint64_t(s.nV) * s.nV};
        if (r > A)
            throw std::invalid_argument(std::string("GPU layout: channel ") + c.name + " joint rank " +
                                        std::to_string(r) + " exceeds nL nV = " + std::to_string(A));
        for (int j = 0; j < 4; ++j)
            if (e.mode[j].size() != uint64_t(m.K) * elems[j])
                throw std::invalid_argument(std::string("GPU layout: channel ") + c.name + " mode " +
                                            std::to_string(j + 1) + " holds " + std::to_string(e.mode[j].size()) +
                                            " values, expected K x " + std::to_string(elems[j]));
        std::vector<uint16_t> dict;
        for (int j = 0; j < 4; ++j)
            for (float f : e.mode[j]) dict.push_back(float_to_half(f));
        w[base + kChPresent] = 1;
        w[base + kChTau] = c.tau;
        w[base + kChJointRank] = e.joint_rank;
        w[base + kChDict] = push_halves(dict);
        w[base + kChOffsets] = uint32_t(w.size());
        uint32_t acc = 0;
        for (uint32_t p = 0; p < P; ++p) {
            w.push_back(acc);
            acc += c.counts[p];
        }
        w.push_back(acc);
        if (acc != c.locations.size() || acc != c.values.size())
            throw std::invalid_argument(std::string("GPU layout: channel ") + c.name +
                                        " counts do not sum to the coefficient count");
        // What the shader indexes with: the membership picks a dictionary, a location a core element
        // (m1 m2 nL nV separable, m1 m2 r joint: spec 6.6, 6.9). Files the reader accepts hold
        // nothing else; an in-memory material might.
        const uint64_t core = r ? uint64_t(s.m1) * s.m2 * r : s.size();
        for (uint32_t p = 0; p < P; ++p)
            if (c.membership[p] >= m.K)
                throw std::invalid_argument(std::string("GPU layout: channel ") + c.name + " patch " + std::to_string(p) +
                                            " names dictionary " + std::to_string(c.membership[p]) + " of " +
                                            std::to_string(m.K));
        for (size_t i = 0; i < c.locations.size(); ++i)
            if (c.locations[i] >= core)
                throw std::invalid_argument(std::string("GPU layout: channel ") + c.name + " coefficient " +
                                            std::to_string(i) + " location " + std::to_string(c.locations[i]) +
                                            " outside the core of " + std::to_string(core) + " elements");
        w[base + kChMembership] = push_bytes(c.membership);
        std::vector<uint8_t> loc(c.locations.size() * 3);
        for (size_t i = 0; i < c.locations.size(); ++i) {
            loc[3 * i] = uint8_t(c.locations[i]);
            loc[3 * i + 1] = uint8_t(c.locations[i] >> 8);
            loc[3 * i + 2] = uint8_t(c.locations[i] >> 16);
        }
        w[base + kChLocations] = push_bytes(loc);
        w[base + kChValues] = push_halves(c.values);
    }
    return w;
}

}  // namespace btfz
