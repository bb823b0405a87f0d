// The bytes the writer produces, read back by hand against the tables of spec/btfz-v1.md (not
// through the reader).
#include <catch2/catch.hpp>

#include <cstring>

#include "../format/src/crc32c.hpp"
#include "btfz/format.hpp"
#include "support.hpp"

using namespace btfz;

namespace {
uint32_t u16(const std::vector<uint8_t>& f, size_t o) { return f[o] | f[o + 1] << 8; }
uint32_t u32(const std::vector<uint8_t>& f, size_t o) { return u16(f, o) | u16(f, o + 2) << 16; }
uint64_t u64(const std::vector<uint8_t>& f, size_t o) { return u32(f, o) | uint64_t(u32(f, o + 4)) << 32; }
float f32(const std::vector<uint8_t>& f, size_t o) {
    const uint32_t x = u32(f, o);
    float v;
    std::memcpy(&v, &x, 4);
    return v;
}
struct Entry {
    std::string type;
    uint8_t channel, compression;
    uint32_t tile, checksum;
    uint64_t offset, stored, uncompressed;
};
std::vector<Entry> index_of(const std::vector<uint8_t>& f) {
    std::vector<Entry> e;
    const uint64_t io = u64(f, 32);
    for (uint32_t i = 0; i < u32(f, 40); ++i) {
        const size_t o = size_t(io + 40 * i);
        e.push_back({std::string(reinterpret_cast<const char*>(&f[o]), 4), f[o + 4], f[o + 5], u32(f, o + 8), u32(f, o + 12),
                     u64(f, o + 16), u64(f, o + 24), u64(f, o + 32)});
        REQUIRE(u16(f, o + 6) == 0);  // reserved flags
    }
    return e;
}
}  // namespace

TEST_CASE("header, index and META bytes follow the spec's tables") {
    test::Params p;  // 23 x 17 texels, 4 x 3 patches, 5 lights, 4 views, K 3, YUV, tau 12
    p.full = true;
    const Material m = test::random_material(p, 51);
    WriteOptions o;
    o.compress = false;
    o.tile_patches_x = 4;
    o.tile_patches_y = 4;
    o.streams = StreamEncoding::Plain;  // the v1.0 tables; the layered chunks are tests/format/layered.cpp's
    const std::vector<uint8_t> f = write_material_memory(m, o);
    const uint8_t id[12] = {0xAB, 'B', 'T', 'F', 'Z', ' ', '1', 0xBB, 0x0D, 0x0A, 0x1A, 0x0A};
    REQUIRE(std::memcmp(f.data(), id, 12) == 0);
    CHECK(u16(f, 12) == 1);
    CHECK(u16(f, 14) == 0);
    CHECK(u32(f, 16) == 1);
    CHECK(u32(f, 20) == 0);
    CHECK(u64(f, 24) == f.size());
    CHECK(u64(f, 32) == 64);
    for (int i = 48; i < 60; ++i) CHECK(f[size_t(i)] == 0);
    CHECK(u32(f, 60) == crc32c(f.data(), 60));
    const uint32_t n = u32(f, 40);
    CHECK(u32(f, 44) == crc32c(&f[64], 40 * n));

    // 6 x 6 patches in tiles of 4 x 4: 2 x 2 tiles; META, NORM, 3 DICT, then 4 tiles x 3 channels x 4 streams.
    const std::vector<Entry> e = index_of(f);
    REQUIRE(n == 5 + 4 * 3 * 4);
    const char* head[] = {"META", "NORM", "DICT", "DICT", "DICT"};
    for (int i = 0; i < 5; ++i) CHECK(e[size_t(i)].type == head[i]);
    CHECK(e[0].channel == 255);
    CHECK(e[0].tile == 0xFFFFFFFFu);
    CHECK(e[3].channel == 1);
    for (size_t i = 0; i < e.size(); ++i) {
        CHECK(e[i].offset % 64 == 0);
        CHECK(e[i].compression == 0);
        CHECK(e[i].stored == e[i].uncompressed);
        CHECK(e[i].checksum == crc32c(&f[size_t(e[i].offset)], size_t(e[i].stored)));
        if (i > 0) CHECK(e[i].offset >= e[i - 1].offset + e[i - 1].stored);  // payload order, no overlap
    }
    const char* streams[] = {"MEMB", "CNTS", "LOCS", "VALS"};
    for (uint32_t t = 0; t < 4; ++t)
        for (uint32_t c = 0; c < 3; ++c)
            for (uint32_t s = 0; s < 4; ++s) {
                const Entry& x = e[5 + (t * 3 + c) * 4 + s];
                CHECK(x.type == streams[s]);
                CHECK(x.channel == c);
                CHECK(x.tile == t);
            }

    // META (spec 6.1).
    const size_t M = size_t(e[0].offset);
    CHECK(u32(f, M + 0) == 23);
    CHECK(u32(f, M + 4) == 17);
    CHECK(u32(f, M + 8) == 4);
    CHECK(u32(f, M + 12) == 3);
    CHECK(u32(f, M + 16) == 5);
    CHECK(u32(f, M + 20) == 4);
    CHECK(u32(f, M + 24) == 3);
    CHECK(u32(f, M + 28) == 3);
    CHECK(u32(f, M + 32) == 4);
    CHECK(u32(f, M + 36) == 4);
    CHECK(u32(f, M + 40) == 7);  // log | YUV | normalise
    CHECK(f32(f, M + 44) == 1e-5f);
    CHECK(u32(f, M + 48) == 0);
    CHECK(u32(f, M + 52) == 0);
    CHECK(f[M + 64] == 'Y');
    CHECK(f[M + 80] == 'U');
    CHECK(u32(f, M + 64 + 4) == 12);
    CHECK(f32(f, M + 64 + 8) == 1e-5f);
    CHECK(f32(f, M + 112) == m.lights[0].theta);
    CHECK(f32(f, M + 112 + 8 * 5 + 4) == m.views[0].phi);
    const size_t w = M + 112 + 8 * 9;
    CHECK(u32(f, w) == m.writer.size());
    CHECK(e[0].uncompressed == 64 + 16 * 3 + 8 * 9 + 8 + m.writer.size() + m.settings.size());

    // NORM (spec 6.2): means then standard deviations, j = l + nL v.
    CHECK(e[1].uncompressed == 8 * 20);
    CHECK(f32(f, size_t(e[1].offset) + 4 * 7) == m.pre.mean[7]);
    CHECK(f32(f, size_t(e[1].offset) + 80 + 4 * 7) == m.pre.stddev[7]);

    // DICT (spec 6.3): mode blocks of K column-major matrices, fp16.
    CHECK(e[2].uncompressed == 2 * 3 * (16 + 9 + 25 + 16));
    const Ensemble& en = m.channels[0].ensemble;
    const size_t mode3 = size_t(e[2].offset) + 2 * 3 * (16 + 9);
    CHECK(half_to_float(uint16_t(u16(f, mode3 + 2 * (2 * 25 + 3 * 5 + 1)))) == en.at(2, 2, 1, 3));  // U(3,k=2)[row 1, atom 3]

    // Streams of tile 3 = (1, 1): patches px 4..5, py 4..5 in row order: 28, 29, 34, 35 (spec 6.5).
    const Entry& memb = e[5 + (3 * 3 + 2) * 4 + 0];
    const Entry& locs = e[5 + (3 * 3 + 2) * 4 + 2];
    const SparseChannel& v = m.channels[2];
    const uint32_t patches[] = {28, 29, 34, 35};
    REQUIRE(memb.uncompressed == 4);
    for (int k = 0; k < 4; ++k) CHECK(f[size_t(memb.offset) + k] == v.membership[patches[k]]);
    REQUIRE(locs.uncompressed == 3 * 4 * 12);
    const size_t first28 = 28 * 12;  // full: every patch has tau coefficients
    const uint32_t l0 = f[size_t(locs.offset)] | f[size_t(locs.offset) + 1] << 8 | f[size_t(locs.offset) + 2] << 16;
    CHECK(l0 == v.locations[first28]);

    // Storage formula: with every patch full, each channel's streams sum to its terms exactly (spec 6.7).
    uint64_t sums[4] = {0, 0, 0, 0};
    for (const Entry& x : e)
        for (int s = 0; s < 4; ++s)
            if (x.type == streams[s] && x.channel == 0) sums[s] += x.uncompressed;
    const StorageTerms t = storage_formula_channel(36, m.shape(), 3, 12);
    CHECK(sums[0] == t.membership);
    CHECK(sums[1] == t.counts);
    CHECK(sums[2] == t.locations);
    CHECK(sums[3] == t.values);
    CHECK(e[2].uncompressed == t.dictionary);
}
