// The ratio-chroma working space (spec 6.11, container v1.3): the CHRM chunk, its checks, and the
// decoders' inverse colour transform.
#include <catch2/catch.hpp>

#include <cmath>

#include "btfz/colour.hpp"
#include "btfz/container.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/info.hpp"
#include "btfz/layout.hpp"
#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "support.hpp"

using namespace btfz;
namespace lay = btfz::layout;
using btfz::test::index_of;
using btfz::test::payload_offset;

namespace {

Material ratio_material(uint32_t seed, bool log) {
    test::Params p;
    p.width = 9; p.height = 7; p.m1 = 3; p.m2 = 3; p.nL = 3; p.nV = 2; p.K = 2; p.tau = 6;
    Material m = test::random_material(p, seed);
    m.pre.log = log;
    m.pre.ratio_chroma = true;
    return m;
}

WriteOptions plain() {
    WriteOptions o;
    o.tile_patches_x = o.tile_patches_y = 2;
    o.streams = StreamEncoding::Plain;
    o.compress = false;
    return o;
}

using test::first_error;

std::vector<uint8_t> file(const std::vector<RawChunk>& c, uint16_t minor = lay::kVersionMinorChroma) {
    return assemble(c, AssembleOptions{lay::kKindMaterial, minor, false, 0});
}

}  // namespace

TEST_CASE("chroma: ratio-chroma files are 1.3 with one CHRM after META, and round-trip") {
    for (bool log : {false, true}) {
        const Material m = ratio_material(3 + log, log);
        for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
            WriteOptions o = plain();
            o.streams = s;
            o.compress = true;
            const std::vector<uint8_t> f = write_material_memory(m, o);
            CHECK(uint16_t(f[14] | f[15] << 8) == lay::kVersionMinorChroma);
            const ValidationResult v = validate_memory(f.data(), f.size());
            CHECK(v.messages.empty());
            const Material r = read_material_memory(f.data(), f.size());
            CHECK(r.pre.ratio_chroma);
            CHECK(r.pre.log == log);
            CHECK(r.channels[0].values == m.channels[0].values);
            const std::string info = info_json_memory(f.data(), f.size());
            CHECK(info.find("\"ratio_chroma\": true") != std::string::npos);
        }
        // Without ratio chroma: no CHRM, the minor of the other features.
        Material n = m;
        n.pre.ratio_chroma = false;
        const std::vector<uint8_t> g = write_material_memory(n, plain());
        CHECK(uint16_t(g[14] | g[15] << 8) == lay::kVersionMinor);
        CHECK(!read_material_memory(g.data(), g.size()).pre.ratio_chroma);
    }
    const std::vector<RawChunk> c = material_chunks(ratio_material(5, false), plain());
    CHECK(index_of(c, lay::kCHRM) == index_of(c, lay::kMETA) + 1);
    const RawChunk& ch = c[index_of(c, lay::kCHRM)];
    CHECK(ch.payload == std::vector<uint8_t>{1, 0, 0, 0, 0, 0, 0, 0});
    CHECK(ch.channel == lay::kNoChannel);
    CHECK(ch.tile == lay::kNoTile);
}

TEST_CASE("chroma: the evaluator undoes ratio chroma: Y = d - e, U = u d, V = v d") {
    for (bool log : {false, true}) {
        const Material m = ratio_material(11, log);
        Material yuv = m;
        yuv.pre.ratio_chroma = false;
        const Evaluator er(m), ey(yuv);
        double worst = 0;
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x)
                for (uint32_t l = 0; l < 3; ++l)
                    for (uint32_t v = 0; v < 2; ++v) {
                        const uint32_t j = l + 3 * v;
                        float c[3];
                        for (int k = 0; k < 3; ++k) c[k] = denormalize(m.pre, j, er.value(size_t(k), x, y, l, v));
                        const double e = m.pre.log_epsilon;
                        const double d = log ? std::exp(double(c[0])) : double(c[0]) + e;
                        const double Y = d - e, U = c[1] * d, V = c[2] * d;
                        const double want[3] = {Y + 1.13983 * V, Y - 0.39465 * U - 0.58060 * V, Y + 2.03211 * U};
                        float got[3], plain_rgb[3];
                        er.rgb(x, y, l, v, got);
                        ey.rgb(x, y, l, v, plain_rgb);
                        for (int k = 0; k < 3; ++k)
                            worst = std::max(worst, std::fabs(got[k] - want[k]) / std::max(1.0, std::fabs(want[k])));
                        if (x == 4 && y == 3 && l == 1 && v == 1) CHECK(got[0] != plain_rgb[0]);  // another transform
                    }
        CHECK(worst < 1e-5);
    }
}

TEST_CASE("chroma: each CHRM check is found with its id and position") {
    const std::vector<RawChunk> chunks = material_chunks(ratio_material(7, false), plain());
    const size_t k = index_of(chunks, lay::kCHRM), meta = index_of(chunks, lay::kMETA);
    REQUIRE(first_error(file(chunks)) == 0);
    int64_t off = 0;
    SECTION("2010: CHRM in a file of minor version 2") {
        REQUIRE(first_error(file(chunks, 2), &off) == issue::kMinorTooOld);
        REQUIRE(off == int64_t(64 + 40 * k));
    }
    SECTION("5013: an unknown model, a nonzero reserved field, a wrong size") {
        std::vector<RawChunk> c = chunks;
        c[k].payload[0] = 2;
        std::vector<uint8_t> f = file(c);
        REQUIRE(first_error(f, &off) == issue::kChroma);
        REQUIRE(off == int64_t(payload_offset(f, k)));
        c = chunks;
        c[k].payload[5] = 1;
        f = file(c);
        REQUIRE(first_error(f, &off) == issue::kChroma);
        REQUIRE(off == int64_t(payload_offset(f, k) + 4));
        c = chunks;
        c[k].payload.resize(4);
        REQUIRE(first_error(file(c)) == issue::kChroma);
    }
    SECTION("5013: ratio chroma without the YUV transform, or twice") {
        std::vector<RawChunk> c = chunks;
        c[meta].payload[lay::meta::preprocess] &= uint8_t(~lay::kPreYuv);
        // RGB channel names come with a clear YUV bit (5004 otherwise): rename Y, U, V to R, G, B.
        for (int i = 0; i < 3; ++i) c[meta].payload[64 + 16 * i] = uint8_t("RGB"[i]);
        REQUIRE(first_error(file(c), &off) == issue::kChroma);
        c = chunks;
        c.insert(c.begin() + long(k) + 1, chunks[k]);
        REQUIRE(first_error(file(c)) == issue::kChroma);
    }
    SECTION("a reader refuses to decode what fails") {
        std::vector<RawChunk> c = chunks;
        c[k].payload[0] = 9;
        const std::vector<uint8_t> f = file(c);
        CHECK_THROWS_AS(read_material_memory(f.data(), f.size()), FormatError);
    }
}

TEST_CASE("chroma: the writer refuses ratio chroma without YUV or without a positive epsilon") {
    Material m = ratio_material(9, false);
    m.pre.yuv = false;
    for (int i = 0; i < 3; ++i) m.channels[size_t(i)].name = "RGB"[i];
    CHECK_THROWS_WITH(write_material_memory(m, plain()), Catch::Contains("needs the YUV transform"));
    m = ratio_material(9, false);
    m.pre.log_epsilon = 0;
    CHECK_THROWS_WITH(write_material_memory(m, plain()), Catch::Contains("log_epsilon"));
}
