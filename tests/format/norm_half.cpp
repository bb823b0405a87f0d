// The compact normalisation table (spec 6.12, container v1.4): NRMH, the per-pair means and standard
// deviations as f16 in two byte planes, in place of NORM; its checks (6001, 6004, 6005, 2010) and
// every reader path (C++ reader, C API, streaming C API, GPU words, stream writer, info).
#include <catch2/catch.hpp>

#include <cstring>

#include "btfz/btfz.h"
#include "btfz/btfz_gpu_layout.h"
#include "btfz/container.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/half.hpp"
#include "btfz/info.hpp"
#include "btfz/layout.hpp"
#include "btfz/reader.hpp"
#include "btfz/stream_writer.hpp"
#include "btfz/validate.hpp"
#include "support.hpp"

using namespace btfz;
namespace lay = btfz::layout;
using btfz::test::index_of;
using btfz::test::payload_offset;

namespace {

// 9 x 7 texels, 3 x 3 patches, 3 lights x 2 views (A = 6 pairs), tiles of 2 x 2 patches.
Material small_material(uint32_t seed) {
    test::Params p;
    p.width = 9; p.height = 7; p.m1 = 3; p.m2 = 3; p.nL = 3; p.nV = 2; p.K = 2; p.tau = 6;
    return test::random_material(p, seed);
}

WriteOptions half_options(bool compress = false) {
    WriteOptions o;
    o.tile_patches_x = o.tile_patches_y = 2;
    o.norm_table = NormTable::F16;
    o.compress = compress;
    return o;
}

uint16_t minor_of(const std::vector<uint8_t>& f) { return uint16_t(f[14] | f[15] << 8); }

size_t count_of(const std::vector<RawChunk>& c, uint32_t type) {
    size_t n = 0;
    for (const RawChunk& x : c) n += x.type == type;
    return n;
}

std::vector<uint8_t> file(const std::vector<RawChunk>& c, uint16_t minor = lay::kVersionMinorNormHalf, bool compress = false) {
    return assemble(c, AssembleOptions{lay::kKindMaterial, minor, compress, 3});
}

float rounded(float x) { return half_to_float(float_to_half(x)); }

using test::first_error;

}  // namespace

TEST_CASE("nrmh: a 2 x 2 table's payload by hand: high bytes of the 8 patterns, then the low bytes") {
    test::Params p;
    p.width = 4; p.height = 4; p.m1 = 2; p.m2 = 2; p.nL = 2; p.nV = 2; p.K = 1; p.tau = 3;
    Material m = test::random_material(p, 5);
    // j = l + nL v. f16: 1 = 0x3C00, -2 = 0xC000, 0.5 = 0x3800, 0.333333 -> 0x3555 (0.33325195),
    // 0.25 = 0x3400, 3 = 0x4200, 0.001 -> 0x1419 (0.0010004044).
    m.pre.mean = {1.f, -2.f, 0.5f, 0.333333f};
    m.pre.stddev = {1.f, 0.25f, 3.f, 0.001f};
    const std::vector<RawChunk> c = material_chunks(m, half_options());
    CHECK(count_of(c, lay::kNORM) == 0);
    REQUIRE(count_of(c, lay::kNRMH) == 1);
    const RawChunk& t = c[index_of(c, lay::kNRMH)];
    CHECK(index_of(c, lay::kNRMH) == index_of(c, lay::kMETA) + 1);  // where NORM would be (spec 5.6)
    CHECK(t.channel == lay::kNoChannel);
    CHECK(t.tile == lay::kNoTile);
    const std::vector<uint8_t> want = {0x3C, 0xC0, 0x38, 0x35, 0x3C, 0x34, 0x42, 0x14,   // high bytes
                                       0x00, 0x00, 0x00, 0x55, 0x00, 0x00, 0x00, 0x19};  // low bytes
    CHECK(t.payload == want);

    const std::vector<uint8_t> f = write_material_memory(m, half_options());
    CHECK(minor_of(f) == lay::kVersionMinorNormHalf);
    CHECK(validate_memory(f.data(), f.size()).messages.empty());
    const Material r = read_material_memory(f.data(), f.size());
    CHECK(r.pre.mean == std::vector<float>{1.f, -2.f, 0.5f, 0.33325195f});
    CHECK(r.pre.stddev == std::vector<float>{1.f, 0.25f, 3.f, 0.0010004044f});
}

TEST_CASE("nrmh: the table round-trips exactly as its f16 rounding; rewriting gives the same bytes") {
    for (bool z : {false, true}) {
        for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
            INFO("zstd " << z << " layered " << (s == StreamEncoding::Layered));
            const Material m = small_material(7);
            WriteOptions o = half_options(z);
            o.streams = s;
            const std::vector<uint8_t> f = write_material_memory(m, o);
            CHECK(minor_of(f) == lay::kVersionMinorNormHalf);  // 4 whatever the streams (1.0 or 1.1 without it)
            CHECK(validate_memory(f.data(), f.size()).messages.empty());
            const Material r = read_material_memory(f.data(), f.size());
            REQUIRE(r.pre.mean.size() == 6);
            size_t changed = 0;
            for (size_t j = 0; j < 6; ++j) {
                CHECK(r.pre.mean[j] == rounded(m.pre.mean[j]));
                CHECK(r.pre.stddev[j] == rounded(m.pre.stddev[j]));
                changed += r.pre.mean[j] != m.pre.mean[j];
            }
            CHECK(changed > 0);  // the random means are not f16 numbers: the rounding is real
            const Preprocess q = norm_table_f16(m.pre);
            CHECK(q.mean == r.pre.mean);
            CHECK(q.stddev == r.pre.stddev);
            CHECK(norm_table_f16(q).mean == q.mean);  // idempotent
            CHECK(r.channels[1].values == m.channels[1].values);
            CHECK(write_material_memory(r, o) == f);
            // The same material with NORM: 8 A bytes instead of 4 A, minor of the other features.
            WriteOptions o32 = o;
            o32.norm_table = NormTable::F32;
            const std::vector<uint8_t> g = write_material_memory(m, o32);
            CHECK(minor_of(g) == (s == StreamEncoding::Layered ? lay::kVersionMinorLayered : lay::kVersionMinor));
            CHECK(read_material_memory(g.data(), g.size()).pre.mean == m.pre.mean);
        }
    }
}

TEST_CASE("nrmh: F16 with other 1.x features is still 1.4; without normalisation there is no table") {
    Material m = small_material(9);
    WriteOptions o = half_options();
    o.value_drop_bits = 6;  // LAYQ: 1.3 alone
    std::vector<uint8_t> f = write_material_memory(m, o);
    CHECK(minor_of(f) == lay::kVersionMinorNormHalf);
    CHECK(validate_memory(f.data(), f.size()).valid());
    m.pre.ratio_chroma = true;  // CHRM: 1.3 alone
    f = write_material_memory(m, o);
    CHECK(minor_of(f) == lay::kVersionMinorNormHalf);
    CHECK(validate_memory(f.data(), f.size()).valid());
    Material n = small_material(9);
    n.pre.normalize = false;
    n.pre.mean.clear();
    n.pre.stddev.clear();
    const std::vector<RawChunk> c = material_chunks(n, half_options());
    CHECK(count_of(c, lay::kNRMH) + count_of(c, lay::kNORM) == 0);
    WriteOptions plain = half_options();
    plain.streams = StreamEncoding::Plain;
    CHECK(minor_of(write_material_memory(n, plain)) == lay::kVersionMinor);
}

TEST_CASE("nrmh: the writer refuses a table that f16 cannot hold, naming the pair") {
    Material m = small_material(3);
    CHECK(norm_table_f16_problem(m.pre).empty());
    m.pre.stddev[4] = 1e-9f;  // below 2^-25: rounds to 0
    std::string why = norm_table_f16_problem(m.pre);
    CHECK(why.find("stddev[4]") != std::string::npos);
    CHECK(why.find("rounds to 0") != std::string::npos);
    CHECK_THROWS_WITH(write_material_memory(m, half_options()), Catch::Contains("stddev[4]"));
    CHECK_THROWS_AS(norm_table_f16(m.pre), std::invalid_argument);
    CHECK(validate_memory(write_material_memory(m).data(), write_material_memory(m).size()).valid());  // NORM holds it
    m = small_material(3);
    m.pre.mean[2] = -70000.f;  // beyond 65504
    why = norm_table_f16_problem(m.pre);
    CHECK(why.find("mean[2]") != std::string::npos);
    CHECK(why.find("-Inf") != std::string::npos);
    m = small_material(3);
    m.pre.stddev[0] = 6e-8f;  // the smallest subnormal, 2^-24: allowed
    CHECK(norm_table_f16_problem(m.pre).empty());
    const std::vector<uint8_t> f = write_material_memory(m, half_options());
    CHECK(read_material_memory(f.data(), f.size()).pre.stddev[0] == half_to_float(1));
}

TEST_CASE("nrmh: each check is found with its id and position") {
    const std::vector<RawChunk> chunks = material_chunks(small_material(11), half_options());
    const size_t k = index_of(chunks, lay::kNRMH), meta = index_of(chunks, lay::kMETA);
    const uint64_t A = 6;
    REQUIRE(first_error(file(chunks)) == 0);
    int64_t off = 0;
    SECTION("2010: NRMH in a file of minor version 3") {
        REQUIRE(first_error(file(chunks, 3), &off) == issue::kMinorTooOld);
        REQUIRE(off == int64_t(64 + 40 * k));
    }
    SECTION("6004: a size other than 4 nL nV, at the entry's uncompressed_bytes") {
        for (long d : {-1L, 1L, -24L}) {
            std::vector<RawChunk> c = chunks;
            c[k].payload.resize(size_t(long(4 * A) + d));
            REQUIRE(first_error(file(c), &off) == issue::kNormHalfSize);
            REQUIRE(off == int64_t(64 + 40 * k + lay::entry::uncompressed_bytes));
        }
    }
    SECTION("6005: a mean Inf or NaN, at its high byte j") {
        for (uint16_t h : {uint16_t(0x7C00), uint16_t(0xFC00), uint16_t(0x7E00)}) {
            std::vector<RawChunk> c = chunks;
            c[k].payload[3] = uint8_t(h >> 8);
            c[k].payload[2 * A + 3] = uint8_t(h);
            const std::vector<uint8_t> f = file(c);
            REQUIRE(first_error(f, &off) == issue::kNormHalfValues);
            REQUIRE(off == int64_t(payload_offset(f, k) + 3));
        }
    }
    SECTION("6005: a standard deviation 0, -0, negative, Inf or NaN, at its high byte A + j") {
        for (uint16_t h : {uint16_t(0x0000), uint16_t(0x8000), uint16_t(0xBC00), uint16_t(0x7C00), uint16_t(0x7C01)}) {
            std::vector<RawChunk> c = chunks;
            c[k].payload[A + 5] = uint8_t(h >> 8);
            c[k].payload[3 * A + 5] = uint8_t(h);
            const std::vector<uint8_t> f = file(c);
            INFO("pattern " << h);
            REQUIRE(first_error(f, &off) == issue::kNormHalfValues);
            REQUIRE(off == int64_t(payload_offset(f, k) + A + 5));
        }
        // The smallest subnormal is a valid standard deviation.
        std::vector<RawChunk> c = chunks;
        c[k].payload[A + 5] = 0;
        c[k].payload[3 * A + 5] = 1;
        REQUIRE(first_error(file(c)) == 0);
    }
    SECTION("6005 in a compressed payload: the payload's start, the message names the byte") {
        // 4 x 4 directions: a 64-byte payload, which the writer compresses (below 64 bytes it does not).
        test::Params p;
        p.width = 6; p.height = 6; p.m1 = 3; p.m2 = 3; p.nL = 4; p.nV = 4; p.K = 1; p.tau = 4;
        std::vector<RawChunk> c = material_chunks(test::random_material(p, 13), half_options());
        const size_t k = index_of(c, lay::kNRMH);
        c[k].payload.assign(64, 0x3C);  // compresses: all patterns 0x3C3C
        c[k].payload[16 + 2] = 0xFC;    // stddev[2] = 0xFC3C, negative: its high byte at A + 2 = 18
        const std::vector<uint8_t> f = file(c, lay::kVersionMinorNormHalf, true);
        REQUIRE(f[64 + 40 * k + lay::entry::compression] == lay::kCompressionZstd);
        const ValidationResult v = validate_memory(f.data(), f.size());
        REQUIRE(v.messages.size() == 1);
        CHECK(v.messages[0].id == issue::kNormHalfValues);
        CHECK(v.messages[0].offset == int64_t(payload_offset(f, k)));
        CHECK(v.messages[0].message.find("uncompressed byte 18") != std::string::npos);
    }
    SECTION("6001: NRMH with NORM, two NRMH, none, or NRMH in a material that is not normalised") {
        std::vector<RawChunk> c = chunks;
        RawChunk norm{lay::kNORM, lay::kNoChannel, lay::kNoTile, std::vector<uint8_t>(8 * A, 0), true};
        for (uint64_t j = 0; j < A; ++j) norm.payload[4 * (A + j) + 3] = 0x3F, norm.payload[4 * (A + j) + 2] = 0x80;  // stddev 1
        c.insert(c.begin() + long(k) + 1, norm);
        REQUIRE(first_error(file(c), &off) == issue::kNormPresence);
        REQUIRE(off == int64_t(64 + 40 * (k + 1)));  // the second table in index order
        c = chunks;
        c.insert(c.begin() + long(k) + 1, chunks[k]);
        REQUIRE(first_error(file(c), &off) == issue::kNormPresence);
        REQUIRE(off == int64_t(64 + 40 * (k + 1)));
        c = chunks;
        c.erase(c.begin() + long(k));
        REQUIRE(first_error(file(c), &off) == issue::kNormPresence);
        REQUIRE(off == -1);
        c = chunks;
        c[meta].payload[lay::meta::preprocess] &= uint8_t(~lay::kPreNormalize);
        REQUIRE(first_error(file(c), &off) == issue::kNormPresence);
        REQUIRE(off == int64_t(64 + 40 * k));
    }
    SECTION("the reader refuses what fails, with the issue id") {
        std::vector<RawChunk> c = chunks;
        c[k].payload[A] = 0;
        c[k].payload[3 * A] = 0;
        const std::vector<uint8_t> f = file(c);
        try {
            read_material_memory(f.data(), f.size());
            FAIL("accepted");
        } catch (const FormatError& e) {
            CHECK(e.issue_id == issue::kNormHalfValues);
            CHECK(std::string(e.what()).find("stddev[0]") != std::string::npos);
        }
    }
    SECTION("NRMH is critical: a reader that does not know it must refuse the file (3009)") {
        const std::vector<uint8_t> f = file(chunks);
        const std::unique_ptr<Reader> r = Reader::open_memory(f.data(), f.size());
        bool found = false;
        for (const ChunkInfo& ci : r->chunks())
            if (ci.type == lay::kNRMH) found = ci.critical() && ci.type_name() == "NRMH";
        CHECK(found);
    }
}

TEST_CASE("nrmh: a newer minor than the reader's is a warning, 1.4 is not") {
    const std::vector<RawChunk> chunks = material_chunks(small_material(12), half_options());
    const ValidationResult v4 = validate_memory(file(chunks).data(), file(chunks).size());
    CHECK(v4.messages.empty());
    const std::vector<uint8_t> f5 = file(chunks, lay::kReaderMinor + 1);
    const ValidationResult v5 = validate_memory(f5.data(), f5.size());
    REQUIRE(v5.messages.size() == 1);
    CHECK(v5.messages[0].id == issue::kNewerMinor);
    CHECK(lay::kReaderMinor == 4);
}

TEST_CASE("nrmh: the C API, its streaming open and the GPU words give the rounded table") {
    const Material m = small_material(21);
    const std::vector<uint8_t> bytes = write_material_memory(m, half_options(true));
    const Material r = read_material_memory(bytes.data(), bytes.size());
    for (bool streaming : {false, true}) {
        INFO("streaming " << streaming);
        btfz_file* f = nullptr;
        REQUIRE((streaming ? btfz_open_memory_streaming : btfz_open_memory)(bytes.data(), bytes.size(), nullptr, &f) == BTFZ_OK);
        const float *mean = nullptr, *sd = nullptr;
        uint64_t n = 0;
        REQUIRE(btfz_get_normalization(f, &mean, &sd, &n) == BTFZ_OK);
        REQUIRE(n == 6);
        for (uint64_t j = 0; j < n; ++j) {
            CHECK(mean[j] == rounded(m.pre.mean[j]));
            CHECK(sd[j] == rounded(m.pre.stddev[j]));
        }
        if (streaming)
            for (uint32_t t = 0, tiles = 0; btfz_tile_count(f, &tiles) == BTFZ_OK && t < tiles; ++t)
                REQUIRE(btfz_load_tile(f, t, 0xFFFFFFFFu) == BTFZ_OK);
        const Evaluator ev(r);
        float a[3], b[3];
        REQUIRE(btfz_eval_sampled(f, 8, 6, 2, 1, a) == BTFZ_OK);
        ev.rgb(8, 6, 2, 1, b);
        for (int k = 0; k < 3; ++k) CHECK(a[k] == b[k]);
        if (!streaming) {
            const uint32_t* words = nullptr;
            uint64_t count = 0;
            REQUIRE(btfz_get_gpu_words(f, &words, &count) == BTFZ_OK);
            const std::vector<uint32_t> want = pack_gpu_material(r);
            REQUIRE(count == want.size());
            CHECK(std::equal(want.begin(), want.end(), words));
            float g;
            std::memcpy(&g, &words[words[BTFZ_GPU_STD] + 5], 4);
            CHECK(g == rounded(m.pre.stddev[5]));
        }
        btfz_close(f);
    }
}

TEST_CASE("nrmh: the stream writer, tile by tile, gives write_material's bytes") {
    const Material m = small_material(23);
    const WriteOptions o = half_options(true);
    Material h = m;
    for (SparseChannel& ch : h.channels) ch.membership.clear(), ch.counts.clear(), ch.locations.clear(), ch.values.clear();
    std::vector<uint8_t> out;
    MaterialStreamWriter w(out, h, o);
    for (uint32_t t = 0; t < w.tile_count(); ++t) {
        std::vector<TileData> tile(m.channels.size());
        for (size_t c = 0; c < m.channels.size(); ++c) {
            const SparseChannel& ch = m.channels[c];
            std::vector<uint64_t> first(ch.counts.size() + 1, 0);
            for (size_t p = 0; p < ch.counts.size(); ++p) first[p + 1] = first[p] + ch.counts[p];
            for (uint32_t p : w.tile_patches(t)) {
                tile[c].membership.push_back(ch.membership[p]);
                tile[c].counts.push_back(ch.counts[p]);
                for (uint64_t i = first[p]; i < first[p + 1]; ++i) {
                    tile[c].locations.push_back(ch.locations[i]);
                    tile[c].values.push_back(ch.values[i]);
                }
            }
        }
        w.add_tile(t, tile);
    }
    w.finish();
    CHECK(out == write_material_memory(m, o));
    CHECK(minor_of(out) == lay::kVersionMinorNormHalf);
    // The stream writer refuses an unrepresentable table up front, as write_material does.
    Material bad = h;
    bad.pre.stddev[1] = 0.f;
    std::vector<uint8_t> out2;
    CHECK_THROWS_WITH(MaterialStreamWriter(out2, bad, o), Catch::Contains("stddev[1]"));
}

TEST_CASE("nrmh: btfz info names the table and its bytes") {
    const Material m = small_material(25);
    const std::vector<uint8_t> f = write_material_memory(m, half_options());
    const std::string text = info_text_memory(f.data(), f.size());
    CHECK(text.find("btfz 1.4 material") != std::string::npos);
    CHECK(text.find("per-angle normalisation (NRMH f16 byte planes, 24 bytes, 24 stored)") != std::string::npos);
    const std::string json = info_json_memory(f.data(), f.size());
    CHECK(json.find("\"norm_table\": {\"chunk\": \"NRMH\", \"encoding\": \"f16\", \"uncompressed_bytes\": 24, \"stored_bytes\": 24}") !=
          std::string::npos);
    CHECK(json.find("\"normalisation\": 24") != std::string::npos);
    const std::vector<uint8_t> g = write_material_memory(m, WriteOptions{});
    CHECK(info_text_memory(g.data(), g.size()).find("(NORM f32, 48 bytes,") != std::string::npos);
    CHECK(info_json_memory(g.data(), g.size()).find("\"chunk\": \"NORM\", \"encoding\": \"f32\", \"uncompressed_bytes\": 48") !=
          std::string::npos);
}
