// The v1.3 quantised values (spec 6.10, LAYQ beside LAYL): the decoded material equals the writer's
// quantise_values exactly, the payload against a hand computation, the error bound of the bit-domain
// quantisation, minor versions, every new error with its id and byte offset, and damage to the
// payload (checksums resealed, so the decoder's own checks are reached).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <random>

#include "btfz/btfz.h"
#include "btfz/container.hpp"
#include "btfz/info.hpp"
#include "btfz/reader.hpp"
#include "btfz/stream_writer.hpp"
#include "btfz/validate.hpp"
#include "joint_support.hpp"
#include "stream_support.hpp"

using namespace btfz;
namespace lay = btfz::layout;

namespace {
WriteOptions qopt(unsigned d, uint32_t tx = 2, uint32_t ty = 2, bool compress = false) {
    WriteOptions o;
    o.streams = StreamEncoding::Layered;
    o.value_drop_bits = d;
    o.tile_patches_x = tx;
    o.tile_patches_y = ty;
    o.compress = compress;
    return o;
}

std::vector<uint8_t> assemble_raw(const std::vector<RawChunk>& chunks, uint16_t minor = lay::kVersionMinorQuantised) {
    return assemble(chunks, AssembleOptions{lay::kKindMaterial, minor, false, 0});
}
using test::first_error;
using test::require_same_streams;
using test::find;
using test::chunk_of;
using test::Entry;

using test::one_patch;

// Spec 6.10 written out again here: the decoded f16 bits of a code.
uint16_t decode(uint16_t scale, unsigned d, uint8_t c) { return uint16_t((c & 0x80) << 8 | (scale - ((c & 0x7F) << d))); }
}  // namespace

TEST_CASE("quantised: random materials round-trip to exactly quantise_values (both kinds, 1-3 channels, empty patches, tilings)") {
    struct Case { test::Params p; uint32_t joint; uint32_t tx, ty; };
    std::vector<Case> cases;
    {
        test::Params p;  // 23 x 17, 4 x 3 patches: edge patches; counts 0..12
        cases.push_back({p, 0, 2, 2});
        p.channels = "Y";
        p.tau = 60;  // counts cross layer boundaries 8 and 32
        cases.push_back({p, 0, 3, 1});
        p.channels = "UV";
        cases.push_back({p, 0, 8, 8});
    }
    {
        test::Params p = test::small_joint_params();
        cases.push_back({p, 4, 2, 2});
        p.channels = "YU";
        cases.push_back({p, 6, 1, 2});
    }
    uint32_t seed = 100;
    size_t dropped = 0, empty = 0;
    for (const Case& cs : cases)
        for (unsigned d : {1u, 3u, 5u, 6u, 7u, 10u}) {
            INFO("case " << cs.p.channels << " joint " << cs.joint << " d " << d);
            const Material m = cs.joint ? test::random_joint_material(cs.p, cs.joint, ++seed) : test::random_material(cs.p, ++seed);
            const Material q = quantise_values(m, d);
            for (size_t c = 0; c < m.channels.size(); ++c) {
                dropped += m.channels[c].values.size() - q.channels[c].values.size();
                for (uint16_t n : m.channels[c].counts) empty += n == 0;
            }
            for (bool z : {false, true}) {
                const WriteOptions o = qopt(d, cs.tx, cs.ty, z);
                const std::vector<uint8_t> f = write_material_memory(m, o);
                REQUIRE(test::minor_of(f) == lay::kVersionMinorQuantised);
                REQUIRE(validate_memory(f.data(), f.size()).messages.empty());
                require_same_streams(read_material_memory(f.data(), f.size()), q);
                // Idempotent: the dequantised material gives the same file.
                REQUIRE(write_material_memory(q, o) == f);
            }
            // Exact f16 of the quantised material (LAYV) decodes to the same values.
            const std::vector<uint8_t> g = write_material_memory(q, qopt(0, cs.tx, cs.ty));
            require_same_streams(read_material_memory(g.data(), g.size()), q);
        }
    CHECK(empty > 0);
    CHECK(dropped > 0);  // d = 1 and 3 span at most one binade below the scale: small values go
}

TEST_CASE("quantised: the streaming writer, tile by tile, writes the same bytes as write_material") {
    test::Params p;
    p.tau = 40;
    const Material m = test::random_material(p, 77);
    const WriteOptions o = qopt(6, 3, 2, true);
    const std::vector<uint8_t> whole = write_material_memory(m, o);
    std::vector<uint8_t> out;
    Material header = m;
    for (auto& ch : header.channels) { ch.membership.clear(); ch.counts.clear(); ch.locations.clear(); ch.values.clear(); }
    MaterialStreamWriter w(out, header, o);
    const auto first = [&](size_t c) {
        std::vector<uint64_t> f(m.patch_count() + 1, 0);
        for (uint32_t q = 0; q < m.patch_count(); ++q) f[q + 1] = f[q] + m.channels[c].counts[q];
        return f;
    };
    std::vector<std::vector<uint64_t>> fc;
    for (size_t c = 0; c < m.channels.size(); ++c) fc.push_back(first(c));
    for (uint32_t t = 0; t < w.tile_count(); ++t) {
        std::vector<TileData> tiles(m.channels.size());
        for (size_t c = 0; c < m.channels.size(); ++c)
            for (uint32_t q : w.tile_patches(t)) {
                const SparseChannel& ch = m.channels[c];
                tiles[c].membership.push_back(ch.membership[q]);
                tiles[c].counts.push_back(ch.counts[q]);
                tiles[c].locations.insert(tiles[c].locations.end(), ch.locations.begin() + long(fc[c][q]), ch.locations.begin() + long(fc[c][q + 1]));
                tiles[c].values.insert(tiles[c].values.end(), ch.values.begin() + long(fc[c][q]), ch.values.begin() + long(fc[c][q + 1]));
            }
        w.add_tile(t, tiles);
    }
    w.finish();
    REQUIRE(out == whole);
}

TEST_CASE("quantised: the LAYQ payload equals a hand computation of spec 6.10") {
    // Magnitudes as f16 bits: scale 0x4800 (8.0); d = 6, steps of 64 bit patterns.
    const std::vector<uint32_t> locs = {7, 3, 50, 9, 20, 1, 33, 4, 60, 2};
    const std::vector<uint16_t> bits = {0x4800, 0xC7C0, 0x47A1, 0x4760, 0x4700, 0x4100, 0x3C00, 0x8001, 0x0000, 0x2000};
    Material m = one_patch(locs, bits);
    const unsigned d = 6;
    // k = round((0x4800 - mag) / 64), ties to the larger magnitude:
    //   0x4800 -> 0; 0x47C0 -> 1; 0x47A1 (diff 95 = 1.48 steps) -> 1; 0x4760 -> 2 (diff 160 = 2.5, tie -> 2);
    //   0x4700 -> 4; 0x4100 (diff 0x700 = 28) -> 28; 0x3C00 (diff 0xC00 = 48) -> 48;
    //   0x8001 (below k = 127: q = 0x4800 - 127*64 = 0x2840, v << q/2) -> dropped; 0 -> dropped;
    //   0x2000 (diff 0x2800 = 160 steps > 127; v = 2^-7 = 0.0078 < q/2, q = 0x2840 = 0.0332) -> dropped.
    const Material q = quantise_values(m, d);
    REQUIRE(q.channels[0].counts[0] == 7);
    const std::vector<uint32_t> want_loc = {7, 3, 50, 9, 20, 1, 33};
    const std::vector<uint16_t> want_val = {0x4800, 0xC7C0, 0x47C0, 0x4780, 0x4700, 0x4100, 0x3C00};
    CHECK(q.channels[0].locations == want_loc);
    CHECK(q.channels[0].values == want_val);
    // 0x47A1 quantises to 0x47C0, the same magnitude as location 3's: ties by ascending location.
    m.channels[0].locations[2] = 2;
    m.channels[0].locations[9] = 50;
    const Material q2 = quantise_values(m, d);
    CHECK(q2.channels[0].locations[1] == 2);
    CHECK(q2.channels[0].locations[2] == 3);
    std::vector<RawChunk> chunks = material_chunks(m, qopt(d));
    const RawChunk* v = chunk_of(chunks, lay::kLAYQ);
    REQUIRE(v);
    REQUIRE(!chunk_of(chunks, lay::kLAYV));
    // Layer 0 is the 7 kept, by ascending location: 1 2 3 7 9 20 33.
    // codes: loc 1 -> 28, 2 -> 1, 3 -> 0x81 (negative, k 1), 7 -> 0, 9 -> 2, 20 -> 4, 33 -> 48.
    const std::vector<uint8_t> want = {6, 0, 0, 0, 0x00, 0x48, 28, 1, 0x81, 0, 2, 4, 48};
    CHECK(v->payload == want);
    const std::vector<uint8_t> f = write_material_memory(m, qopt(d));
    require_same_streams(read_material_memory(f.data(), f.size()), q2);
}

TEST_CASE("quantised: the error of a kept value is at most 2^(d-1) bit patterns, 2^(d-10) relative (normal f16)") {
    std::mt19937 rng(9);
    std::uniform_int_distribution<int> mag(1, 0x7BFF);
    for (unsigned d = 1; d <= 10; ++d) {
        INFO("d " << d);
        size_t kept = 0;
        for (int trial = 0; trial < 4000; ++trial) {
            const uint16_t scale = uint16_t(mag(rng));
            const uint16_t a = uint16_t(std::uniform_int_distribution<int>(1, scale)(rng));
            const std::vector<uint32_t> locs = {0, 1};
            const std::vector<uint16_t> vals = {scale, uint16_t(a | (trial & 1 ? 0x8000 : 0))};
            const Material q = quantise_values(one_patch(locs, vals), d);
            const auto& ch = q.channels[0];
            REQUIRE(ch.values[0] == scale);  // the largest is the scale itself
            if (ch.counts[0] < 2) continue;
            ++kept;
            const uint16_t b = ch.values[1];
            REQUIRE((b & 0x8000) == (vals[1] & 0x8000));
            const uint16_t mb = b & 0x7fff;
            REQUIRE(mb >= 1);
            REQUIRE((scale - mb) % (1u << d) == 0);
            const unsigned kmax = std::min(127u, unsigned(scale - 1) >> d);
            const double va = half_to_float(a), vb = half_to_float(mb);
            if ((unsigned(scale - a) + (1u << d >> 1) - 1) >> d <= kmax) {
                REQUIRE(std::abs(int(mb) - int(a)) <= int(1u << (d - 1)));
                if (a >= 0x0400 && mb >= 0x0400) REQUIRE(std::abs(va - vb) <= std::ldexp(std::abs(va), int(d) - 10));
            } else {
                // Below the codes' range: the smallest magnitude, kept only when nearer than 0.
                REQUIRE(mb == scale - (kmax << d));
                REQUIRE(2 * va >= vb);
            }
        }
        CHECK(kept > 100);
    }
}

TEST_CASE("quantised: minor 3 only with LAYQ, plain streams and d > 10 are refused") {
    const Material m = test::random_material(test::Params{}, 3);
    WriteOptions o = qopt(0);
    CHECK(test::minor_of(write_material_memory(m, o)) == lay::kVersionMinorLayered);
    o.streams = StreamEncoding::Plain;
    CHECK(test::minor_of(write_material_memory(m, o)) == lay::kVersionMinor);
    const Material j = test::random_joint_material(test::small_joint_params(), 3, 4);
    CHECK(test::minor_of(write_material_memory(j, test::small_joint_options(StreamEncoding::Layered, false))) == lay::kVersionMinorJoint);
    CHECK(test::minor_of(write_material_memory(j, qopt(5))) == lay::kVersionMinorQuantised);
    o.value_drop_bits = 5;
    CHECK_THROWS_AS(write_material_memory(m, o), std::invalid_argument);  // plain
    CHECK_THROWS_AS(write_material_memory(m, qopt(11)), std::invalid_argument);
    CHECK_THROWS_AS(quantise_values(m, 11), std::invalid_argument);
    require_same_streams(quantise_values(m, 0), m);
}

TEST_CASE("quantised: btfz info reports LAYQ as the values stream, 4 + 2 P' + N bytes beside the formula's 2 N") {
    test::Params p;
    p.channels = "Y";
    p.tau = 30;
    const Material m = test::random_material(p, 31);
    const Material q = quantise_values(m, 7);
    uint64_t N = 0, Pn = 0;
    for (uint16_t n : q.channels[0].counts) N += n, Pn += n > 0;
    // tiles of 8 x 8 patches: one tile, one LAYQ
    const std::vector<uint8_t> f = write_material_memory(m, qopt(7, 8, 8));
    const std::string j = info_json_memory(f.data(), f.size());
    CHECK(j.find("\"version\": \"1.3\"") != std::string::npos);
    CHECK(j.find("\"value_encoding\": \"quantised\"") != std::string::npos);
    const std::string key = "\"values\": {\"uncompressed_bytes\": " + std::to_string(4 + 2 * Pn + N) +
                            ", \"stored_bytes\": " + std::to_string(4 + 2 * Pn + N) + ", \"formula_bytes\": " +
                            std::to_string(2 * uint64_t(m.patch_count()) * p.tau) + "}";
    CHECK(j.find(key) != std::string::npos);
    CHECK(info_text_memory(f.data(), f.size()).find("values LAYQ") != std::string::npos);
    const std::vector<uint8_t> g = write_material_memory(m, qopt(0, 8, 8));
    CHECK(info_json_memory(g.data(), g.size()).find("value_encoding") == std::string::npos);
}

TEST_CASE("quantised: each defect of LAYQ is found with its id and byte offset") {
    // Two patches (4 x 2 texels, patches of 2 x 2, one tile): counts 3 and 2.
    test::Params p;
    p.width = 4; p.height = 2; p.m1 = 2; p.m2 = 2; p.nL = 4; p.nV = 4; p.K = 1; p.channels = "Y"; p.tau = 3;
    Material m = test::random_material(p, 8);
    auto& ch = m.channels[0];
    ch.counts = {3, 2};
    ch.locations = {5, 1, 9, 4, 2};
    ch.values = {0x4400, 0xC200, 0x3C00, 0x3800, 0x3000};  // 4, -3, 1 | 0.5, 0.125
    const unsigned d = 7;
    std::vector<RawChunk> chunks = material_chunks(m, qopt(d, 8, 8));
    RawChunk* v = chunk_of(chunks, lay::kLAYQ);
    REQUIRE(v);
    // 4 header bytes, scales 0x4400 and 0x3800 at 4 and 6, codes at 8.. by ascending location:
    // patch 0 at 1 5 9 (-3, 4, 1), patch 1 at 2 4 (0.125, 0.5); k = (scale - bits) / 128.
    const std::vector<uint8_t> want = {7, 0, 0, 0, 0x00, 0x44, 0x00, 0x38,
                                       0x80 | 4, 0, 16, 16, 0};
    REQUIRE(v->payload == want);
    REQUIRE(first_error(assemble_raw(chunks)) == 0);
    const std::vector<uint8_t> original = v->payload;
    int64_t off = -1;
    auto payload_at = [&](const std::vector<uint8_t>& f, uint64_t pos) { return int64_t(find(f, "LAYQ").offset + pos); };
    SECTION("drop_bits 0 and 11") {
        for (uint8_t bad : {uint8_t(0), uint8_t(11)}) {
            v->payload[0] = bad;
            const auto f = assemble_raw(chunks);
            CHECK(first_error(f, &off) == issue::kQuantHeader);
            CHECK(off == payload_at(f, 0));
        }
    }
    SECTION("a reserved byte") {
        v->payload[2] = 1;
        const auto f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kQuantHeader);
        CHECK(off == payload_at(f, 2));
        // In a file newer than this reader it is ignored (spec 4), with warning 2004 only.
        const auto g = assemble_raw(chunks, lay::kReaderMinor + 1);
        CHECK(first_error(g) == 0);
    }
    SECTION("a scale NaN, Inf, 0 or negative") {
        for (uint16_t s : {uint16_t(0x7E00), uint16_t(0x7C00), uint16_t(0), uint16_t(0xB800)}) {
            INFO("scale " << s);
            v->payload[6] = uint8_t(s);
            v->payload[7] = uint8_t(s >> 8);
            const auto f = assemble_raw(chunks);
            CHECK(first_error(f, &off) == issue::kQuantHeader);
            CHECK(off == payload_at(f, 6));
        }
    }
    SECTION("a code whose k << d is not < the scale") {
        // Patch 1, scale 0x3800 = 14336 = 112 x 128: k = 112 reaches 0.
        v->payload[11] = 112;
        const auto f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kQuantCode);
        CHECK(off == payload_at(f, 11));
        v->payload[11] = 111;  // the smallest magnitude, 128 = a subnormal: valid
        CHECK(first_error(assemble_raw(chunks)) == 0);
    }
    SECTION("a patch whose codes have no k = 0") {
        v->payload[12] = 1;  // patch 1: codes 16, 1
        const auto f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kQuantScale);
        CHECK(off == payload_at(f, 11));
    }
    SECTION("a sign flip is still a valid file") {
        v->payload[10] = 0x80 | 16;
        CHECK(first_error(assemble_raw(chunks)) == 0);
    }
    SECTION("wrong size, one byte short or long, and a truncated header") {
        for (size_t n : {original.size() - 1, original.size() + 1, size_t(3)}) {
            v->payload.resize(n);
            const auto f = assemble_raw(chunks);
            CHECK(first_error(f, &off) == issue::kCoefficientSize);
            CHECK(off == int64_t(find(f, "LAYQ").entry + 32));  // the entry's uncompressed_bytes
            v->payload = original;
        }
    }
    SECTION("LAYQ with LOCS, and VALS with LAYL") {
        RawChunk* l = chunk_of(chunks, lay::kLAYL);
        l->type = lay::kLOCS;
        auto f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLayeredMixed);
        CHECK(off == int64_t(find(f, "LAYQ").entry));
        l->type = lay::kLAYL;
        v->type = lay::kVALS;
        v->payload.assign(10, 0);
        f = assemble_raw(chunks);
        CHECK(first_error(f, &off) == issue::kLayeredMixed);
        CHECK(off == int64_t(find(f, "VALS").entry));
    }
    SECTION("LAYQ beside LAYV in one tile: a repeated value chunk") {
        RawChunk extra = *v;
        extra.type = lay::kLAYV;
        chunks.push_back(extra);
        CHECK(first_error(assemble_raw(chunks)) == issue::kStreamPresence);
    }
    SECTION("LAYQ in a file of minor version 2, and what a 1.2 reader meets") {
        const auto f = assemble_raw(chunks, lay::kVersionMinorJoint);
        CHECK(first_error(f, &off) == issue::kMinorTooOld);
        CHECK(off == int64_t(find(f, "LAYQ").entry));
        try {
            read_material_memory(f.data(), f.size());
            FAIL("accepted");
        } catch (const FormatError& e) {
            CHECK(e.issue_id == issue::kMinorTooOld);
        }
        // A 1.2 reader does not know the critical type LAYQ: for it, any unknown critical type.
        v->type = lay::fourcc('L', 'A', 'Y', 'Z');
        const auto g = assemble_raw(chunks);
        CHECK(first_error(g) == issue::kUnknownCritical);
    }
}

TEST_CASE("quantised: damage to LAYQ payloads, checksums resealed, never crashes, and reader and validator agree") {
    for (bool joint : {false, true}) {
        test::Params p = test::small_joint_params();
        p.tau = 12;
        const Material m = joint ? test::random_joint_material(p, 5, 3) : test::random_material(p, 3);
        const std::vector<uint8_t> f = write_material_memory(m, qopt(4, 2, 2, false));
        uint32_t count;
        std::memcpy(&count, &f[40], 4);
        size_t tried = 0, rejected = 0;
        for (uint32_t i = 0; i < count; ++i) {
            const size_t e = 64 + 40 * size_t(i);
            if (std::memcmp(&f[e], "LAYQ", 4) != 0) continue;
            uint64_t off, n;
            std::memcpy(&off, &f[e + 16], 8);
            std::memcpy(&n, &f[e + 24], 8);
            for (uint64_t b = 0; b < n; ++b)
                for (uint8_t x : {uint8_t(0x80), uint8_t(0x01), uint8_t(0x7F)}) {
                    std::vector<uint8_t> d = f;
                    d[off + b] ^= x;
                    reseal(d);
                    bool ok = true;
                    try {
                        read_material_memory(d.data(), d.size());
                    } catch (const FormatError&) {
                        ok = false;
                    }
                    REQUIRE(ok == validate_memory(d.data(), d.size()).valid());
                    ++tried;
                    rejected += !ok;
                }
        }
        CHECK(tried > 100);
        CHECK(rejected > 0);
    }
}

TEST_CASE("quantised: the C API, whole and tile by tile (streaming), gives the quantised values") {
    test::Params p;
    p.tau = 30;
    const Material m = test::random_material(p, 55);
    const Material q = quantise_values(m, 8);
    const std::vector<uint8_t> f = write_material_memory(m, qopt(8, 2, 2, true));
    btfz_file* whole = nullptr;
    btfz_file* st = nullptr;
    REQUIRE(btfz_open_memory(f.data(), f.size(), nullptr, &whole) == BTFZ_OK);
    REQUIRE(btfz_open_memory_streaming(f.data(), f.size(), nullptr, &st) == BTFZ_OK);
    uint32_t tiles = 0;
    REQUIRE(btfz_tile_count(st, &tiles) == BTFZ_OK);
    for (uint32_t t = 0; t < tiles; ++t) REQUIRE(btfz_load_tile(st, t, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    for (uint32_t c = 0; c < 3; ++c) {
        for (btfz_file* h : {whole, st}) {
            const void* v = nullptr;
            const void* l = nullptr;
            uint64_t nv = 0, nl = 0;
            REQUIRE(btfz_get_stream(h, c, BTFZ_STREAM_VALUES, &v, &nv) == BTFZ_OK);
            REQUIRE(btfz_get_stream(h, c, BTFZ_STREAM_LOCATIONS, &l, &nl) == BTFZ_OK);
            REQUIRE(nv == 2 * q.channels[c].values.size());
            REQUIRE(std::memcmp(v, q.channels[c].values.data(), size_t(nv)) == 0);
            const uint8_t* lb = static_cast<const uint8_t*>(l);
            for (size_t i = 0; i < q.channels[c].locations.size(); ++i)
                REQUIRE((lb[3 * i] | lb[3 * i + 1] << 8 | lb[3 * i + 2] << 16) == int(q.channels[c].locations[i]));
        }
    }
    btfz_close(whole);
    btfz_close(st);
}

TEST_CASE("quantised: canonical_order sorts each patch by |value|, ties by location, and keeps the rest") {
    // One patch: f16 0x3C00 = 1, 0xBC00 = -1 (a tie in |value|), 0x4000 = 2, 0x3800 = 0.5.
    const Material m = one_patch({7, 3, 9, 1}, {0x3C00, 0xBC00, 0x3800, 0x4000});
    const Material c = canonical_order(m);
    CHECK(c.channels[0].locations == std::vector<uint32_t>{1, 3, 7, 9});
    CHECK(c.channels[0].values == std::vector<uint16_t>{0x4000, 0xBC00, 0x3C00, 0x3800});
    CHECK(c.channels[0].counts == m.channels[0].counts);
    // Already canonical: unchanged.
    require_same_streams(canonical_order(c), c);
    Material bad = m;
    bad.channels[0].values.pop_back();
    CHECK_THROWS_AS(canonical_order(bad), std::invalid_argument);
}
