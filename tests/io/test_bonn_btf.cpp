// The DFMF reader against values computed by hand from the factors, for every colour model, scalar
// size and header version, and its rejection of malformed files; its matrix-product path against a
// scalar reference on random files; `btfz bench dfmf` at a small shape.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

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

// Bonn's DFMF layout (btflib), written out again independently of the reader.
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

// ---- The matrix-product reader (DfmfDecode::gemm) against the scalar path -------------------------

namespace {
// A random DFMF file: factors uniform in [-1, 1] (U) and [0, 1] (SxV), a different k per channel.
DfmfFile random_file(uint32_t seed, int32_t model, uint32_t W, uint32_t H, const uint32_t k[3], const uint8_t sizes[3]) {
    uint32_t rng = seed * 2654435761u + 1;
    auto uni = [&] { rng = rng * 1664525u + 1013904223u; return double(rng >> 8) / double(1u << 24); };
    DfmfFile f;
    f.colour_model = model;
    f.width = W;
    f.height = H;
    for (uint32_t i = 0; i < 4; ++i) f.lights.push_back({0.2f * float(i), 0.7f * float(i) - 1.f});
    for (uint32_t i = 0; i < 3; ++i) f.views.push_back({0.25f * float(i), 1.1f * float(i) - 2.f});
    const uint32_t rows = 12;
    for (int c = 0; c < 3; ++c) {
        btfz_test::DfmfChannel ch;
        ch.scalar_size = sizes[c];
        ch.k = k[c];
        // Scaled by 1/k so the values (and the log models' exponents) stay of order 1.
        for (uint32_t i = 0; i < rows * ch.k; ++i) ch.U.push_back((2 * uni() - 1) / std::sqrt(double(ch.k)));
        for (uint32_t i = 0; i < W * H * ch.k; ++i) ch.SxV.push_back(uni() / std::sqrt(double(ch.k)));
        f.channels.push_back(ch);
    }
    return f;
}

// How far a float product may stray from the exact value: float accumulation of k terms is off by
// at most about sqrt(k) (random rounding) to k (worst case) units of 6e-8 of sum_q |u_q s_q|.
double channel_tolerance(const DfmfFile& f, int c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) {
    const btfz_test::DfmfChannel& ch = f.channels[c];
    double mag = 0;
    for (uint32_t q = 0; q < ch.k; ++q)
        mag += std::abs(DfmfFile::stored(ch.U[(size_t(v) * f.lights.size() + l) * ch.k + q], ch.scalar_size) *
                        DfmfFile::stored(ch.SxV[(size_t(y) * f.width + x) * ch.k + q], ch.scalar_size));
    return 1.2e-7 * std::sqrt(double(ch.k)) * mag + 1e-12;
}

// The value of channel j of rgb and its tolerance, for colour models 0 (identity), 4 (a sum of three
// channels) and 12 (exp per channel), with the cosine flag.
void expected_with_tolerance(const DfmfFile& f, uint32_t x, uint32_t y, uint32_t l, uint32_t v, double e[3], double tol[3]) {
    expected_rgb(f, x, y, l, v, e);
    double tc[3];
    for (int c = 0; c < 3; ++c) tc[c] = channel_tolerance(f, c, x, y, l, v);
    for (int j = 0; j < 3; ++j) {
        if (f.colour_model == 0) tol[j] = tc[j];
        else if (f.colour_model == 4) tol[j] = tc[0] + tc[1] + tc[2];
        else tol[j] = (e[j] + 1e-5) * tc[j] * 1.01;  // 12: d(exp c) = exp(c) dc
        if (f.cosine_flag) tol[j] /= std::cos(double(f.lights[l].theta));
        tol[j] += 2.4e-7 * std::abs(e[j]);  // the result's own float rounding
    }
}

struct Region {
    int64_t x0, y0;
    uint32_t w, h;
};

std::vector<float> read_region(const Source& s, const Region& r) {
    std::vector<float> out(size_t(3) * r.w * r.h * s.lights().size() * s.views().size());
    s.read_rgb(r.x0, r.y0, r.w, r.h, out.data());
    return out;
}
}  // namespace

TEST_CASE("DFMF: matrix-product reader equals the factor products to float rounding", "[io][dfmf][gemm]") {
    const auto dir = btfz_test::scratch("dfmf_gemm");
    struct Case {
        int32_t model;
        uint32_t cosine;
        uint32_t k[3];
        uint8_t sizes[3];
    };
    const Case cases[] = {
        {0, 0, {12, 12, 12}, {4, 4, 4}},  // full rank: k = lights x views
        {0, 1, {7, 1, 30}, {2, 4, 8}},    // k above the row count, one component, every scalar size
        {4, 0, {5, 9, 3}, {4, 8, 2}},
        {12, 1, {20, 16, 11}, {4, 4, 4}},
    };
    // Regions that stick out on every side, one texel, and whole rows (the statistics pass's reads).
    const Region regions[] = {{-3, -2, 9, 6}, {4, 5, 5, 4}, {6, 0, 1, 1}, {0, 0, 11, 7}, {-1, 3, 13, 2}};
    uint32_t seed = 1;
    for (const Case& cs : cases) {
        INFO("colour model " << cs.model << ", cosine " << cs.cosine << ", k " << cs.k[0] << "," << cs.k[1] << "," << cs.k[2]);
        DfmfFile f = random_file(seed++, cs.model, 11, 7, cs.k, cs.sizes);
        f.cosine_flag = cs.cosine;
        const std::string path = (dir / ("r" + std::to_string(seed) + ".btf")).string();
        btfz_test::write_bytes(path, f.bytes());
        const BonnBtfSource scalar(path, {DfmfDecode::scalar, 1, 0});
        const BonnBtfSource one(path, {DfmfDecode::gemm, 1, 0});
        const BonnBtfSource two(path, {DfmfDecode::gemm, 2, 0});
        const BonnBtfSource tiled(path, {DfmfDecode::gemm, 2, 5});  // tiles of 5 texels: tiles cut region rows
        CHECK(one.multiply_adds() == uint64_t(cs.k[0] + cs.k[1] + cs.k[2]) * 12 * 77);
        const uint32_t nL = 4, nV = 3;
        for (const Region& r : regions) {
            INFO("region " << r.x0 << "," << r.y0 << " " << r.w << "x" << r.h);
            const auto ref = read_region(scalar, r), a = read_region(one, r), b = read_region(two, r),
                       t = read_region(tiled, r);
            // The thread count does not change a value; neither does the tiling much (another BLAS shape).
            CHECK(a == b);
            size_t bad = 0, bad_scalar = 0, bad_tiled = 0;
            for (int c = 0; c < 3; ++c)
                for (uint32_t v = 0; v < nV; ++v)
                    for (uint32_t l = 0; l < nL; ++l)
                        for (uint32_t ty = 0; ty < r.h; ++ty)
                            for (uint32_t tx = 0; tx < r.w; ++tx) {
                                const uint32_t x = uint32_t(std::clamp<int64_t>(r.x0 + tx, 0, 10));
                                const uint32_t y = uint32_t(std::clamp<int64_t>(r.y0 + ty, 0, 6));
                                double e[3], tol[3];
                                expected_with_tolerance(f, x, y, l, v, e, tol);
                                const size_t i = (((c * nV + v) * nL + l) * r.h + ty) * r.w + tx;
                                bad += std::abs(a[i] - e[c]) > tol[c];
                                bad_tiled += std::abs(t[i] - e[c]) > tol[c];
                                // The scalar path accumulates in double: closer than the bound, and the
                                // two paths differ by at most both bounds.
                                bad_scalar += std::abs(ref[i] - e[c]) > tol[c] || std::abs(double(a[i]) - ref[i]) > 2 * tol[c];
                            }
            CHECK(bad == 0);
            CHECK(bad_tiled == 0);
            CHECK(bad_scalar == 0);
        }
        // One pair's image: the same values as the full read.
        std::vector<float> img(3 * 77), img_scalar(3 * 77);
        one.read_image(3, 2, img.data());
        scalar.read_image(3, 2, img_scalar.data());
        const auto whole = read_region(one, {0, 0, 11, 7});
        size_t bad = 0;
        for (int c = 0; c < 3; ++c)
            for (uint32_t t = 0; t < 77; ++t) {
                const float w = whole[((c * nV + 2) * nL + 3) * 77 + t];
                bad += std::abs(img[c * 77 + t] - w) > 1e-6f * (1 + std::abs(w));
                bad += std::abs(img_scalar[c * 77 + t] - w) > 1e-5f * (1 + std::abs(w));
            }
        CHECK(bad == 0);
    }
}

TEST_CASE("DFMF: reader threads follow BTFZ_THREADS", "[io][dfmf][gemm]") {
    const char* old = std::getenv("BTFZ_THREADS");
    const std::string saved = old ? old : "";
    setenv("BTFZ_THREADS", "3", 1);
    CHECK(dfmf_threads() == 3);
    const auto dir = btfz_test::scratch("dfmf_threads");
    btfz_test::write_bytes(dir / "t.btf", small_file(0, 4, 4, 4).bytes());
    CHECK(BonnBtfSource((dir / "t.btf").string()).options().threads == 3);
    CHECK(BonnBtfSource((dir / "t.btf").string(), {DfmfDecode::gemm, 1, 0}).options().threads == 1);
    setenv("BTFZ_THREADS", "zero", 1);
    CHECK(dfmf_threads() >= 1);
    CHECK(dfmf_threads() == std::max(1u, std::thread::hardware_concurrency()));
    if (old) setenv("BTFZ_THREADS", saved.c_str(), 1);
    else unsetenv("BTFZ_THREADS");
    CHECK_THROWS_WITH(BonnBtfSource((dir / "t.btf").string(), {DfmfDecode::gemm, 300, 0}),
                      Catch::Contains("t.btf") && Catch::Contains("threads 300"));
}

TEST_CASE("DFMF: the sgemm ceiling measurement", "[io][dfmf][gemm]") {
    const double g = dfmf_sgemm_gflops(64, 48, 80, 1, 0.01);
    CHECK(g > 0.1);
    CHECK_THROWS_WITH(dfmf_sgemm_gflops(0, 4, 4), Catch::Contains("empty shape"));
}

TEST_CASE("cli: btfz bench dfmf at a small shape", "[io][dfmf][cli]") {
    const std::string btfz = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";
    if (!std::filesystem::exists(btfz)) { WARN("skipped: " << btfz << " not built"); return; }
    const auto dir = btfz_test::scratch("dfmf_bench");
    const std::string log = (dir / "out.json").string();
    const std::string cmd = btfz + " bench dfmf --size 12 --directions 5 --scalar-rows all --repeats 1 --json --dir " +
                            (dir / "tmp").string() + " > " + log;
    std::filesystem::create_directories(dir / "tmp");
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream f(log);
    const std::string out((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    auto number = [&](const std::string& key) {
        const size_t at = out.find("\"" + key + "\": ");
        REQUIRE(at != std::string::npos);
        return std::stod(out.substr(at + key.size() + 4));
    };
    CHECK(out.front() == '{');
    CHECK(number("pairs") == 25);
    CHECK(number("rank") == 25);  // full rank: min(25 pairs, 144 texels)
    CHECK(number("flops") == Approx(2.0 * 3 * 25 * 25 * 144));
    CHECK(out.find("\"extrapolated\": false") != std::string::npos);
    CHECK(out.find("\"machine\": \"native (") != std::string::npos);
    CHECK(number("ratio_to_sgemm") > 0);
    CHECK(number("max_abs_value") > 0.1);
    CHECK(number("max_abs_difference") < 1e-6);
    // The benchmark file is gone afterwards.
    CHECK(std::filesystem::is_empty(dir / "tmp"));
    CHECK(std::system((btfz + " bench dfmf --size 0 2>/dev/null").c_str()) != 0);
}
