// Stream-level helpers the layered and quantised stream tests share (spec 5.1, 6.6, 6.8, 6.10).
#pragma once

#include <catch2/catch.hpp>

#include <cstring>
#include <vector>

#include "btfz/container.hpp"
#include "btfz/format.hpp"
#include "support.hpp"

namespace btfz::test {

inline void require_same_streams(const Material& a, const Material& b) {
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        INFO("channel " << a.channels[c].name);
        REQUIRE(a.channels[c].membership == b.channels[c].membership);
        REQUIRE(a.channels[c].counts == b.channels[c].counts);
        REQUIRE(a.channels[c].locations == b.channels[c].locations);
        REQUIRE(a.channels[c].values == b.channels[c].values);
    }
}

// Index entry of the first chunk of `type` (spec 5.1): its payload offset and uncompressed size.
struct Entry { uint64_t entry = 0, offset = 0, bytes = 0; };
inline Entry find(const std::vector<uint8_t>& f, const char* type) {
    uint32_t count;
    std::memcpy(&count, &f[40], 4);
    for (uint32_t i = 0; i < count; ++i) {
        const size_t e = 64 + 40 * size_t(i);
        if (std::memcmp(&f[e], type, 4) == 0) {
            Entry r;
            r.entry = e;
            std::memcpy(&r.offset, &f[e + 16], 8);
            std::memcpy(&r.bytes, &f[e + 32], 8);
            return r;
        }
    }
    FAIL("no chunk " << type);
    return {};
}
inline RawChunk* chunk_of(std::vector<RawChunk>& chunks, uint32_t type) {
    for (auto& c : chunks)
        if (c.type == type) return &c;
    return nullptr;
}

// One 2 x 2 patch (a 2 x 2 texel material, channel Y) with the given coefficients, in magnitude order.
inline Material one_patch(const std::vector<uint32_t>& locs, const std::vector<uint16_t>& vals, uint32_t nL = 8, uint32_t nV = 8) {
    test::Params p;
    p.width = 2; p.height = 2; p.m1 = 2; p.m2 = 2; p.nL = nL; p.nV = nV; p.K = 1;
    p.channels = "Y";
    p.tau = uint32_t(locs.size());
    p.full = true;
    Material m = test::random_material(p, 5);
    m.channels[0].locations = locs;
    m.channels[0].values = vals;
    return m;
}

}  // namespace btfz::test
