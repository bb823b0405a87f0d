// The v1.1 layered stream encoding of locations and values (spec 6.8): exact round trips, the
// payload bytes against a hand computation, truncation and corruption, progressive prefixes, and
// the same decoded material (C API, GPU words) as the v1.0 encoding.
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstring>
#include <numeric>

#include "btfz/btfz.h"
#include "btfz/container.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/info.hpp"
#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "stream_support.hpp"
#include "support.hpp"

using namespace btfz;

namespace {
WriteOptions options(StreamEncoding e, uint32_t tx = 8, uint32_t ty = 8, bool compress = true) {
    WriteOptions o;
    o.streams = e;
    o.tile_patches_x = tx;
    o.tile_patches_y = ty;
    o.compress = compress;
    return o;
}

// The order spec 6.8 defines for a layered patch: |value| non-increasing (f16 bits without the
// sign), equal magnitudes by ascending location. Written here from the spec, not from the writer.
Material canonical(Material m) {
    for (auto& ch : m.channels) {
        uint64_t first = 0;
        for (uint16_t n : ch.counts) {
            std::vector<std::pair<uint32_t, uint16_t>> q;
            for (uint64_t i = first; i < first + n; ++i) q.emplace_back(ch.locations[i], ch.values[i]);
            std::sort(q.begin(), q.end(), [](const auto& a, const auto& b) {
                const int ma = a.second & 0x7fff, mb = b.second & 0x7fff;
                return ma != mb ? ma > mb : a.first < b.first;
            });
            for (size_t i = 0; i < q.size(); ++i) {
                ch.locations[first + i] = q[i].first;
                ch.values[first + i] = q[i].second;
            }
            first += n;
        }
    }
    return m;
}

// Keeps at most z coefficients per patch (the first z: a progressive prefix).
Material prefix(Material m, uint32_t z) {
    for (auto& ch : m.channels) {
        std::vector<uint32_t> loc;
        std::vector<uint16_t> val;
        uint64_t first = 0;
        for (auto& n : ch.counts) {
            const uint16_t k = uint16_t(std::min<uint32_t>(n, z));
            loc.insert(loc.end(), ch.locations.begin() + long(first), ch.locations.begin() + long(first + k));
            val.insert(val.end(), ch.values.begin() + long(first), ch.values.begin() + long(first + k));
            first += n;
            n = k;
        }
        ch.locations = loc;
        ch.values = val;
    }
    return m;
}

std::vector<uint8_t> assemble_raw(const std::vector<RawChunk>& chunks, uint16_t minor = layout::kVersionMinorLayered) {
    return assemble(chunks, AssembleOptions{layout::kKindMaterial, minor, false, 0});
}
// Header field version_minor (spec 3, offset 14).
uint16_t minor_of(const std::vector<uint8_t>& f) { return uint16_t(f[14] | f[15] << 8); }
using test::first_error;
using test::require_same_streams;
using test::find;
using test::chunk_of;
using test::Entry;

using test::one_patch;
}  // namespace

TEST_CASE("layered: LAYL and LAYV payloads equal a hand computation of spec 6.8") {
    // 10 coefficients: layers [0, 8) and [8, 10). Magnitudes 10..1 (f16 of small integers).
    const std::vector<uint32_t> locs = {200, 3, 112, 17, 255, 256, 9, 100, 65541, 40};
    std::vector<uint16_t> vals;
    for (int i = 10; i >= 1; --i) vals.push_back(float_to_half(i % 2 ? -float(i) : float(i)));
    // Room for location 65541: 2 x 2 x 256 x 128 = 131072 positions.
    const Material big = one_patch(locs, vals, 256, 128);
    const std::vector<RawChunk> chunks = material_chunks(big, options(StreamEncoding::Layered));
    const RawChunk* l = nullptr;
    const RawChunk* v = nullptr;
    for (const auto& c : chunks) {
        if (c.type == layout::kLAYL) l = &c;
        if (c.type == layout::kLAYV) v = &c;
        REQUIRE(c.type != layout::kLOCS);
        REQUIRE(c.type != layout::kVALS);
    }
    REQUIRE(l);
    REQUIRE(v);
    // Layer 0 sorted: 3 9 17 100 112 200 255 256 -> deltas 3 6 8 83 12 88 55 1;
    // layer 1 sorted: 40 65541 -> deltas 40 65501.
    const uint32_t deltas[10] = {3, 6, 8, 83, 12, 88, 55, 1, 40, 65501};
    // The value paired with each stored location (magnitude order above: 10 at 200, 9 at 3, ...).
    const int mags[10] = {9, 4, 7, 3, 8, 10, 6, 5, 1, 2};
    REQUIRE(l->payload.size() == 30);
    REQUIRE(v->payload.size() == 20);
    for (int i = 0; i < 10; ++i) {
        INFO("stored element " << i);
        CHECK(l->payload[i] == (deltas[i] & 0xFF));
        CHECK(l->payload[10 + i] == ((deltas[i] >> 8) & 0xFF));
        CHECK(l->payload[20 + i] == ((deltas[i] >> 16) & 0xFF));
        const uint16_t h = float_to_half(mags[i] % 2 ? -float(mags[i]) : float(mags[i]));
        CHECK(v->payload[i] == (h & 0xFF));
        CHECK(v->payload[10 + i] == (h >> 8));
    }
    const std::vector<uint8_t> f = write_material_memory(big, options(StreamEncoding::Layered));
    CHECK(minor_of(f) == 1);
    require_same_streams(read_material_memory(f.data(), f.size()), big);
}

TEST_CASE("layered: random materials round-trip exactly (tilings, edge patches, 1-3 channels, counts across layer boundaries)") {
    struct Case { test::Params p; uint32_t tx, ty; };
    std::vector<Case> cases;
    for (const char* chans : {"Y", "UV", "YUV"})
        for (uint32_t tau : {0u, 1u, 7u, 8u, 9u, 31u, 32u, 33u, 128u, 200u}) {
            test::Params p;
            p.channels = chans;
            p.tau = tau;
            p.nL = 6; p.nV = 5;  // 4 x 3 x 6 x 5 = 360 positions
            cases.push_back({p, 2, 3});
        }
    test::Params full;
    full.full = true; full.tau = 32; full.width = 8; full.height = 6;
    cases.push_back({full, 1, 1});
    test::Params large;  // a count of 700: layers 8, 24, 96, 384 and a partial one of 188
    large.width = 8; large.height = 6; large.m1 = 4; large.m2 = 4; large.nL = 8; large.nV = 8; large.tau = 700;
    large.channels = "Y";
    cases.push_back({large, 8, 8});
    uint32_t seed = 100;
    for (const auto& c : cases) {
        INFO("channels " << c.p.channels << " tau " << c.p.tau << " full " << c.p.full);
        const Material m = canonical(test::random_material(c.p, seed++));
        for (bool z : {false, true}) {
            const std::vector<uint8_t> f = write_material_memory(m, options(StreamEncoding::Layered, c.tx, c.ty, z));
            const Material r = read_material_memory(f.data(), f.size());
            require_same_streams(r, m);
            REQUIRE(validate_memory(f.data(), f.size()).valid());
            // The v1.0 encoding of the same material decodes to the same streams.
            const std::vector<uint8_t> g = write_material_memory(m, options(StreamEncoding::Plain, c.tx, c.ty, z));
            REQUIRE(minor_of(g) == 0);
            require_same_streams(read_material_memory(g.data(), g.size()), r);
        }
    }
}

TEST_CASE("layered: ties of |value| come back by ascending location (the canonical order)") {
    // Equal magnitudes (and signs mixed) written in descending location order.
    const uint16_t a = float_to_half(0.5f), b = float_to_half(-0.5f), c = float_to_half(0.25f);
    const Material m = one_patch({30, 20, 10, 5}, {a, b, a, c});
    const std::vector<uint8_t> f = write_material_memory(m, options(StreamEncoding::Layered));
    const Material r = read_material_memory(f.data(), f.size());
    CHECK(r.channels[0].locations == std::vector<uint32_t>{10, 20, 30, 5});
    CHECK(r.channels[0].values == std::vector<uint16_t>{a, b, a, c});
    // The v1.0 encoding keeps the writer's order of ties.
    const std::vector<uint8_t> g = write_material_memory(m, options(StreamEncoding::Plain));
    CHECK(read_material_memory(g.data(), g.size()).channels[0].locations == std::vector<uint32_t>{30, 20, 10, 5});
}

TEST_CASE("layered: a prefix ending on a layer boundary is stored as the first layers of the full patch") {
    test::Params p;
    p.width = 4; p.height = 3; p.m1 = 4; p.m2 = 3; p.nL = 6; p.nV = 5; p.tau = 150; p.full = true; p.channels = "Y";
    const Material m = canonical(test::random_material(p, 77));  // one patch of 150: layers 8, 24, 96, 22
    const std::vector<RawChunk> all = material_chunks(m, options(StreamEncoding::Layered));
    const RawChunk* L = nullptr;
    const RawChunk* V = nullptr;
    for (const auto& c : all) {
        if (c.type == layout::kLAYL) L = &c;
        if (c.type == layout::kLAYV) V = &c;
    }
    for (uint32_t z : {8u, 32u, 128u}) {
        INFO("prefix " << z);
        const Material pm = prefix(m, z);
        std::vector<RawChunk> part = material_chunks(pm, options(StreamEncoding::Layered));
        const RawChunk* l = chunk_of(part, layout::kLAYL);
        const RawChunk* v = chunk_of(part, layout::kLAYV);
        for (uint32_t i = 0; i < z; ++i)
            for (int j = 0; j < 3; ++j) REQUIRE(l->payload[j * z + i] == L->payload[j * 150 + i]);
        for (uint32_t i = 0; i < z; ++i)
            for (int j = 0; j < 2; ++j) REQUIRE(v->payload[j * z + i] == V->payload[j * 150 + i]);
        // And it decodes to the first z coefficients of the full decode.
        const std::vector<uint8_t> f = write_material_memory(m, options(StreamEncoding::Layered));
        const std::vector<uint8_t> g = assemble_raw(part);
        require_same_streams(read_material_memory(g.data(), g.size()), prefix(read_material_memory(f.data(), f.size()), z));
    }
}

TEST_CASE("layered: every truncation is rejected as truncated") {
    test::Params p;
    p.width = 9; p.height = 7; p.m1 = 3; p.m2 = 3; p.nL = 3; p.nV = 2; p.K = 2; p.tau = 12;
    for (bool z : {false, true}) {
        const std::vector<uint8_t> f = write_material_memory(test::random_material(p, 43), options(StreamEncoding::Layered, 2, 2, z));
        REQUIRE_NOTHROW(read_material_memory(f.data(), f.size()));
        for (size_t n = 0; n < f.size(); ++n) {
            INFO("length " << n << " of " << f.size());
            std::vector<uint8_t> t(f.begin(), f.begin() + long(n));
            try {
                read_material_memory(t.data(), t.size());
                FAIL("truncated file accepted");
            } catch (const FormatError& e) {
                REQUIRE(e.kind == ErrorKind::Truncated);
            }
            REQUIRE(!validate_memory(t.data(), t.size()).valid());
        }
    }
}

TEST_CASE("layered: corrupt deltas are rejected with the issue id and the offset") {
    // One patch of 10 (layers [0, 8), [8, 10)) in a 2 x 2 x 8 x 8 = 256-position core tensor.
    std::vector<uint16_t> vals;
    for (int i = 10; i >= 1; --i) vals.push_back(float_to_half(float(i)));
    const Material m = one_patch({5, 200, 17, 3, 99, 180, 64, 250, 1, 128}, vals);
    std::vector<RawChunk> chunks = material_chunks(m, options(StreamEncoding::Layered));
    RawChunk* l = chunk_of(chunks, layout::kLAYL);
    REQUIRE(l->payload.size() == 30);
    const auto original = l->payload;
    int64_t off = 0;

    SECTION("a delta that reaches past m1 m2 nL nV") {
        // Element 3 of layer 0 (sorted 3 5 17 64 ...): high byte 1 makes it >= 65536 > 256.
        l->payload[20 + 3] = 1;
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLocationRange);
        CHECK(off == int64_t(find(f, "LAYL").offset + 3));
        try {
            read_material_memory(f.data(), f.size());
            FAIL();
        } catch (const FormatError& e) {
            CHECK(e.issue_id == issue::kLocationRange);
            CHECK(e.chunk == "LAYL[Y] tile 0");
            CHECK(e.offset == find(f, "LAYL").offset + 3);
        }
    }
    SECTION("a sum of deltas past the size, each delta small") {
        l->payload[7] = 255;  // last of layer 0: 250 + ... the layer's sum exceeds 255
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLocationRange);
        CHECK(off == int64_t(find(f, "LAYL").offset + 7));
    }
    SECTION("a delta of 0 inside a layer (locations not increasing)") {
        l->payload[2] = 0;  // element 2 of layer 0
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLayeredOrder);
        CHECK(off == int64_t(find(f, "LAYL").offset + 2));
        try {
            read_material_memory(f.data(), f.size());
            FAIL();
        } catch (const FormatError& e) {
            CHECK(e.issue_id == issue::kLayeredOrder);
            CHECK(std::string(e.what()).find("layer [0, 8)") != std::string::npos);
        }
    }
    SECTION("a first delta of 0 in a layer is location 0, valid") {
        l->payload[8] = 0;  // first of layer 1: location 0, then 0 + 128
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f) == 0);
        const Material r = read_material_memory(f.data(), f.size());
        CHECK(r.channels[0].locations[8] == 0);  // value 2 now sits at location 0
        CHECK(r.channels[0].locations[9] == 127);  // 0 + the unchanged delta 127
    }
    SECTION("locations repeated across layers") {
        l->payload[8] = 3;  // layer 1's first location becomes 3, already in layer 0
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f) == issue::kLocationDuplicate);
    }
    SECTION("layers out of magnitude order") {
        RawChunk* v = chunk_of(chunks, layout::kLAYV);
        v->payload[10 + 8] = 0x7B;  // a value of layer 1 larger than all of layer 0
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f) == issue::kValueOrder);
    }
    SECTION("LAYL with VALS") {
        RawChunk* v = chunk_of(chunks, layout::kLAYV);
        v->type = layout::kVALS;
        const std::vector<uint8_t> f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLayeredMixed);
        CHECK(off == int64_t(find(f, "VALS").entry));
    }
    SECTION("layered chunks in a file of minor version 0") {
        const std::vector<uint8_t> f = assemble_raw(chunks, 0);
        CHECK(first_error(f, &off) == issue::kMinorTooOld);
        CHECK(off == int64_t(find(f, "LAYL").entry));
    }
    l->payload = original;
}

TEST_CASE("layered: damaging any byte never crashes the reader or the validator") {
    test::Params p;
    p.width = 7; p.height = 5; p.m1 = 3; p.m2 = 2; p.nL = 3; p.nV = 3; p.K = 2; p.tau = 20;
    for (bool z : {false, true}) {
        const std::vector<uint8_t> f = write_material_memory(test::random_material(p, 9), options(StreamEncoding::Layered, 2, 2, z));
        for (size_t i = 0; i < f.size(); ++i) {
            std::vector<uint8_t> d = f;
            d[i] ^= 0x5A;
            reseal(d);  // checksums right, so the damage reaches the stream checks
            try {
                read_material_memory(d.data(), d.size());
            } catch (const FormatError&) {
            }
            validate_memory(d.data(), d.size());
        }
    }
    SUCCEED();
}

TEST_CASE("layered: C API values and GPU words equal those of the v1.0 encoding") {
    test::Params p;
    p.tau = 40;
    const Material m = canonical(test::random_material(p, 12));
    const std::vector<uint8_t> a = write_material_memory(m, options(StreamEncoding::Plain, 2, 2));
    const std::vector<uint8_t> b = write_material_memory(m, options(StreamEncoding::Layered, 2, 2));
    REQUIRE(a != b);
    btfz_file* fa = nullptr;
    btfz_file* fb = nullptr;
    REQUIRE(btfz_open_memory(a.data(), a.size(), nullptr, &fa) == BTFZ_OK);
    REQUIRE(btfz_open_memory(b.data(), b.size(), nullptr, &fb) == BTFZ_OK);
    const uint32_t* wa = nullptr;
    const uint32_t* wb = nullptr;
    uint64_t na = 0, nb = 0;
    REQUIRE(btfz_get_gpu_words(fa, &wa, &na) == BTFZ_OK);
    REQUIRE(btfz_get_gpu_words(fb, &wb, &nb) == BTFZ_OK);
    REQUIRE(na == nb);
    CHECK(std::memcmp(wa, wb, size_t(na) * 4) == 0);
    for (uint32_t y = 0; y < m.height; y += 4)
        for (uint32_t x = 0; x < m.width; x += 3) {
            float ra[3], rb[3];
            REQUIRE(btfz_eval_sampled(fa, x, y, 1, 2, ra) == BTFZ_OK);
            REQUIRE(btfz_eval_sampled(fb, x, y, 1, 2, rb) == BTFZ_OK);
            for (int k = 0; k < 3; ++k) CHECK(ra[k] == rb[k]);
        }
    for (int s = 0; s < 4; ++s) {
        const void* da = nullptr;
        const void* db = nullptr;
        uint64_t ba = 0, bb = 0;
        REQUIRE(btfz_get_stream(fa, 0, s, &da, &ba) == BTFZ_OK);
        REQUIRE(btfz_get_stream(fb, 0, s, &db, &bb) == BTFZ_OK);
        REQUIRE(ba == bb);
        CHECK(std::memcmp(da, db, size_t(ba)) == 0);
    }
    btfz_close(fa);
    btfz_close(fb);
}

TEST_CASE("layered: btfz info counts LAYL and LAYV as the location and value streams, formula-sized") {
    test::Params p;
    p.full = true;
    p.tau = 20;
    const Material m = test::random_material(p, 21);
    const std::vector<uint8_t> f = write_material_memory(m, options(StreamEncoding::Layered, 2, 2));
    const std::string j = info_json_memory(f.data(), f.size());
    CHECK(j.find("\"version\": \"1.1\"") != std::string::npos);
    // 6 x 6 patches x 20 coefficients: 2160 location bytes and 1440 value bytes per channel, as
    // the formula; stored smaller (zstd on sorted deltas) but never larger.
    const uint64_t P = m.patch_count();
    REQUIRE(P == 36);
    for (const auto& [key, per] : {std::pair<std::string, uint64_t>{"\"locations\": {", 3}, {"\"values\": {", 2}}) {
        size_t n = 0;
        for (size_t at = j.find(key); at != std::string::npos; at = j.find(key, at + 1), ++n) {
            unsigned long long u = 0, s = 0, fm = 0;
            REQUIRE(std::sscanf(j.c_str() + at + key.size(), "\"uncompressed_bytes\": %llu, \"stored_bytes\": %llu, \"formula_bytes\": %llu", &u, &s, &fm) == 3);
            CHECK(u == per * P * 20);
            CHECK(fm == u);
            CHECK(s <= u);
        }
        CHECK(n == 3);
    }
    CHECK(j.find("\"coefficients\": " + std::to_string(P * 20)) != std::string::npos);
}

TEST_CASE("layered: C API streaming at a layer-boundary prefix equals the v1.0 file loaded at that prefix") {
    test::Params p;
    p.tau = 60;  // counts 0..60: patches end inside layers 0, 1 and 2
    const Material m = canonical(test::random_material(p, 14));
    const std::vector<uint8_t> a = write_material_memory(m, options(StreamEncoding::Plain, 3, 3));
    const std::vector<uint8_t> b = write_material_memory(m, options(StreamEncoding::Layered, 3, 3));
    for (uint32_t z : {8u, 32u}) {
        INFO("prefix " << z);
        btfz_file* fa = nullptr;
        btfz_file* fb = nullptr;
        REQUIRE(btfz_open_memory_streaming(a.data(), a.size(), nullptr, &fa) == BTFZ_OK);
        REQUIRE(btfz_open_memory_streaming(b.data(), b.size(), nullptr, &fb) == BTFZ_OK);
        for (uint32_t t = 0; t < 4; ++t) {  // 6 x 6 patches in tiles of 3 x 3
            REQUIRE(btfz_load_tile(fa, t, z) == BTFZ_OK);
            REQUIRE(btfz_load_tile(fb, t, z) == BTFZ_OK);
        }
        const Material want = prefix(m, z);
        for (uint32_t c = 0; c < 3; ++c) {
            const void* la = nullptr;
            const void* lb = nullptr;
            uint64_t na = 0, nb = 0;
            REQUIRE(btfz_get_stream(fa, c, BTFZ_STREAM_LOCATIONS, &la, &na) == BTFZ_OK);
            REQUIRE(btfz_get_stream(fb, c, BTFZ_STREAM_LOCATIONS, &lb, &nb) == BTFZ_OK);
            REQUIRE(na == 3 * want.channels[c].locations.size());
            REQUIRE(nb == na);
            CHECK(std::memcmp(la, lb, size_t(na)) == 0);
            const uint8_t* l = static_cast<const uint8_t*>(lb);
            for (size_t q = 0; q < want.channels[c].locations.size(); ++q)
                REQUIRE(uint32_t(l[3 * q] | l[3 * q + 1] << 8 | l[3 * q + 2] << 16) == want.channels[c].locations[q]);
        }
        const uint32_t* wa = nullptr;
        const uint32_t* wb = nullptr;
        uint64_t na = 0, nb = 0;
        REQUIRE(btfz_get_gpu_words(fa, &wa, &na) == BTFZ_OK);
        REQUIRE(btfz_get_gpu_words(fb, &wb, &nb) == BTFZ_OK);
        REQUIRE(na == nb);
        CHECK(std::memcmp(wa, wb, size_t(na) * 4) == 0);
        btfz_close(fa);
        btfz_close(fb);
    }
}
