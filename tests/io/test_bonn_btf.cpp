// The DFMF reader against values computed by hand from the factors, for every colour model, scalar
// size and header version, and its rejection of malformed files.
#include <catch2/catch.hpp>

#include <cmath>

#include "btfz/colour.hpp"
#include "btfz/io/bonn_btf.hpp"
#include "btfz/io/source.hpp"
#include "dfmf_writer.hpp"

using namespace btfz;
using namespace btfz::io;
using btfz_test::DfmfFile;

namespace {
DfmfFile small_file(int32_t model, uint8_t s0, uint8_t s1, uint8_t s2) {
    DfmfFile f;
    f.colour_model = model;
    f.width = 5;
    f.height = 3;
    f.lights = {{0.f, 0.f}, {0.6f, 1.f}, {1.2f, -2.f}};
    f.views = {{0.f, 0.f}, {0.9f, 2.5f}};
    const uint8_t sizes[3] = {s0, s1, s2};
    const uint32_t ks[3] = {2, 3, 1};
    for (int c = 0; c < 3; ++c) {
        btfz_test::DfmfChannel ch;
        ch.scalar_size = sizes[c];
        ch.k = ks[c];
        // Small multiples of 1/64 so fp16 files hold them exactly, different per channel/row.
        for (uint32_t r = 0; r < 6; ++r)
            for (uint32_t q = 0; q < ch.k; ++q) ch.U.push_back((int((r * 7 + q * 3 + c * 5) % 13) - 4) / 64.0 + 0.25);
        for (uint32_t t = 0; t < 15; ++t)
            for (uint32_t q = 0; q < ch.k; ++q) ch.SxV.push_back(((t * 5 + q * 11 + c) % 17) / 32.0 + 0.5);
        f.channels.push_back(ch);
    }
    return f;
}

// REFERENCE.md section 5, written out again independently of the reader.
void expected_rgb(const DfmfFile& f, uint32_t x, uint32_t y, uint32_t l, uint32_t v, double rgb[3]) {
    double c[3];
    for (int i = 0; i < 3; ++i) c[i] = f.channel_value(i, x, y, l, v);
    const double eps = 1e-5;
    auto yuv = [&](double Y, double U, double V) {
        rgb[0] = Y + 1.13983 * V;
        rgb[1] = Y - 0.39465 * U - 0.58060 * V;
        rgb[2] = Y + 2.03211 * U;
    };
    auto sgn = [](double a) { return a > 0 ? 1.0 : a < 0 ? -1.0 : 0.0; };
    switch (f.colour_model) {
        case 0: for (int i = 0; i < 3; ++i) rgb[i] = c[i]; break;
        case 1: yuv(c[0], c[1], c[2]); break;
        case 3:
            for (int j = 0; j < 3; ++j) rgb[j] = c[0] * f.matrix[j] + c[1] * f.matrix[3 + j] + c[2] * f.matrix[6 + j] + f.mean[j];
            break;
        case 4: rgb[0] = c[0] + c[1] - c[2]; rgb[1] = c[0] + c[2]; rgb[2] = c[0] - c[1] - c[2]; break;
        case 9: yuv(std::exp(c[0]) - eps, c[1], c[2]); break;
        case 10:
            yuv(std::exp(c[0]) - eps, sgn(c[1]) * std::exp(std::abs(c[1]) + std::log(eps)),
                sgn(c[2]) * std::exp(std::abs(c[2]) + std::log(eps)));
            break;
        case 11: {
            const double Y = std::exp(c[0]) - eps;
            yuv(Y, c[1] * (Y + eps), c[2] * (Y + eps));
            break;
        }
        case 12: for (int i = 0; i < 3; ++i) rgb[i] = std::exp(c[i]) - eps; break;
    }
    if (f.cosine_flag)
        for (int i = 0; i < 3; ++i) rgb[i] /= std::cos(double(f.lights[l].theta));
}

void check_against_factors(const DfmfFile& f, const std::string& path) {
    btfz_test::write_bytes(path, f.bytes());
    const auto src = open_source(path);
    REQUIRE(src->width() == f.width);
    REQUIRE(src->height() == f.height);
    REQUIRE(src->lights().size() == 3);
    REQUIRE(src->views().size() == 2);
    // A region that sticks out on the left and bottom: clamped texels repeat the edge.
    const int64_t x0 = -2, y0 = 1;
    const uint32_t w = 4, h = 3, nL = 3, nV = 2;
    std::vector<float> out(size_t(3) * w * h * nL * nV);
    src->read_rgb(x0, y0, w, h, out.data());
    for (int c = 0; c < 3; ++c)
        for (uint32_t v = 0; v < nV; ++v)
            for (uint32_t l = 0; l < nL; ++l)
                for (uint32_t ty = 0; ty < h; ++ty)
                    for (uint32_t tx = 0; tx < w; ++tx) {
                        const uint32_t x = uint32_t(std::max<int64_t>(0, x0 + tx)), y = uint32_t(std::min<int64_t>(2, y0 + ty));
                        double e[3];
                        expected_rgb(f, x, y, l, v, e);
                        const float got = out[(((c * nV + v) * nL + l) * h + ty) * w + tx];
                        CHECK(got == Approx(e[c]).epsilon(2e-6).margin(1e-6));
                    }
    std::vector<float> img(3 * 15);
    src->read_image(2, 1, img.data());
    for (int c = 0; c < 3; ++c)
        for (uint32_t y = 0; y < 3; ++y)
            for (uint32_t x = 0; x < 5; ++x) {
                double e[3];
                expected_rgb(f, x, y, 2, 1, e);
                CHECK(img[(c * 3 + y) * 5 + x] == Approx(e[c]).epsilon(2e-6).margin(1e-6));
            }
}
}  // namespace

TEST_CASE("DFMF: values equal the factor products, every colour model", "[io][dfmf]") {
    const auto dir = btfz_test::scratch("dfmf_models");
    for (int32_t model : {0, 1, 3, 4, 9, 10, 11, 12}) {
        INFO("colour model " << model);
        DfmfFile f = small_file(model, 4, 2, 8);
        if (model == 3) {
            const float m[9] = {0.5f, 0.25f, -0.125f, 0.75f, -0.5f, 0.3f, 0.1f, 0.2f, 0.9f};
            std::copy(m, m + 9, f.matrix);
            f.mean[0] = 0.1f; f.mean[1] = -0.2f; f.mean[2] = 0.3f;
        }
        if (model == 10) f.channels[1].U[0] = -f.channels[1].U[0];  // exercise sign()
        check_against_factors(f, (dir / ("m" + std::to_string(model) + ".btf")).string());
    }
}

TEST_CASE("DFMF: cosine flag, header versions, signature without R", "[io][dfmf]") {
    const auto dir = btfz_test::scratch("dfmf_versions");
    DfmfFile f = small_file(0, 2, 2, 2);
    f.cosine_flag = 1;
    check_against_factors(f, (dir / "cos.btf").string());
    for (uint32_t version : {1u, 2u, 3u, 4u}) {
        INFO("version " << version);
        DfmfFile g = small_file(1, 4, 4, 4);
        g.version = version;
        g.rotations_flag = version % 2 == 0;
        if (version > 1) g.cosine_flag = 1;
        check_against_factors(g, (dir / ("v" + std::to_string(version) + ".btf")).string());
    }
    DfmfFile g = small_file(0, 4, 4, 4);
    btfz_test::write_bytes(dir / "h.btf", g.bytes());
    const BonnBtfSource src((dir / "h.btf").string());
    CHECK(src.header().channel_names == std::vector<std::string>{"X", "Y", "Z"});
    CHECK(src.header().channels[1].k == 3);
}

TEST_CASE("DFMF: malformed files are rejected naming the file and the field", "[io][dfmf][bad]") {
    const auto dir = btfz_test::scratch("dfmf_bad");
    const std::string p = (dir / "bad.btf").string();
    const auto good = small_file(0, 4, 2, 8).bytes();
    // Every truncation length fails cleanly.
    for (size_t n = 0; n < good.size(); n += (n < 400 ? 1 : 7)) {
        btfz_test::write_bytes(p, std::vector<uint8_t>(good.begin(), good.begin() + n));
        CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("bad.btf"));
    }
    btfz_test::write_bytes(p, std::vector<uint8_t>(good.begin(), good.end() - 1));
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("truncated") && Catch::Contains("SxV"));
    auto trailing = good;
    trailing.push_back(0);
    btfz_test::write_bytes(p, trailing);
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("unexpected bytes"));
    auto sig = good;
    sig[1] = 'X';
    btfz_test::write_bytes(p, sig);
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("signature"));

    DfmfFile f = small_file(0, 4, 4, 4);
    f.meta_size_delta = 4;
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("meta block size"));

    f = small_file(7, 4, 4, 4);
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("colour model 7"));

    f = small_file(0, 4, 4, 4);
    f.channels[2].SxV.resize(f.channels[2].SxV.size() - 3);  // fewer texels than width x height
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("truncated") && Catch::Contains("channel 2 SxV"));

    f = small_file(0, 4, 4, 4);
    f.lights[2] = f.lights[1];
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("duplicates direction 1"));

    f = small_file(0, 4, 4, 4);
    f.views[1].theta = 1.8f;
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("view directions") && Catch::Contains("below the horizon"));

    f = small_file(0, 5, 4, 4);
    btfz_test::write_bytes(p, f.bytes());
    CHECK_THROWS_WITH(BonnBtfSource(p), Catch::Contains("scalar size 5"));
}

TEST_CASE("DFMF: corrupted bytes never crash the reader", "[io][dfmf][bad]") {
    const auto dir = btfz_test::scratch("dfmf_fuzz");
    const std::string p = (dir / "f.btf").string();
    const auto good = small_file(1, 2, 4, 8).bytes();
    uint32_t rng = 12345;
    auto next = [&] { rng = rng * 1664525u + 1013904223u; return rng >> 8; };
    int rejected = 0;
    for (int trial = 0; trial < 300; ++trial) {
        auto b = good;
        for (int k = 0; k < 3; ++k) b[next() % 700 % b.size()] = uint8_t(next());
        btfz_test::write_bytes(p, b);
        try {
            const BonnBtfSource src(p);
            std::vector<float> out(3 * 15 * 6);
            src.read_rgb(0, 0, 5, 3, out.data());
        } catch (const std::runtime_error& e) {
            ++rejected;
            CHECK_THAT(std::string(e.what()), Catch::Contains("f.btf"));
        }
    }
    CHECK(rejected > 100);
}
