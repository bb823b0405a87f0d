// compare's figures against hand computations (compare.hpp states the definitions).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "btfz/engine/compare.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/source.hpp"
#include "quality/quality_fixture.hpp"

using namespace btfz;
using btfz_quality::ArraySource;
using btfz_quality::identity_material;

namespace {
const std::vector<Direction> kOne{Direction{0.f, 0.f}};

// u'v' worked out by hand from the sRGB matrix (IEC 61966-2-1), independent of chromaticity_uv.
void uv_by_hand(double r, double g, double b, double& u, double& v) {
    const double X = 0.4124 * r + 0.3576 * g + 0.1805 * b, Y = 0.2126 * r + 0.7152 * g + 0.0722 * b,
                 Z = 0.0193 * r + 0.1192 * g + 0.9505 * b;
    u = 4 * X / (X + 15 * Y + 3 * Z);
    v = 9 * Y / (X + 15 * Y + 3 * Z);
}
}  // namespace

TEST_CASE("compare: PSNR, log PSNR, MRE, SNR and colour error of a 2x2 material by hand") {
    // Source texels (R, G, B): t0 grey 0.5, t1 grey 1, t2 grey 0.25, t3 (2, 1, 0.5).
    // Decoded: t1 R = 1.5, t2 G = 0, t3 R = 3 (clipped to the peak 2); the rest exact.
    const std::vector<float> S = {0.5f, 1.f, 0.25f, 2.f, 0.5f, 1.f, 0.25f, 1.f, 0.5f, 1.f, 0.25f, 0.5f};
    const std::vector<float> D = {0.5f, 1.5f, 0.25f, 3.f, 0.5f, 1.f, 0.f, 1.f, 0.5f, 1.f, 0.25f, 0.5f};
    ArraySource src(2, 2, kOne, kOne, {S});
    const Material m = identity_material(2, 2, 2, 2, kOne, kOne, {D});
    engine::CompareParams p;
    p.bytes = 1000;
    const engine::CompareResult r = engine::compare(src, m, p);

    // 12 values; nearest rank ceil(0.999 * 12) = 12: the largest, 2.
    CHECK(r.peak == 2.0);
    REQUIRE(r.pairs.size() == 1);
    // Clipped squared errors 0.5^2 + 0.25^2 + 0 over 12 values: 10 log10(4 / (0.3125 / 12)) = 21.8639 dB.
    CHECK(r.btfz.psnr_rgb == Approx(21.8639).epsilon(1e-5));
    CHECK(r.btfz.mse == Approx(0.3125 / 12));
    const double delta = 0.002;
    const double l1 = std::log(1.5 + delta) - std::log(1.0 + delta), l2 = std::log(delta) - std::log(0.25 + delta);
    CHECK(r.btfz.psnr_log == Approx(10 * std::log10(std::pow(std::log(1001.0), 2) / ((l1 * l1 + l2 * l2) / 12))));
    CHECK(r.btfz.mre == Approx((0.5 / 1.002 + 0.25 / 0.252) / 12));
    // Unclipped per channel: R sum S^2 = 5.3125, errors 0.25 + 1; G 2.3125 over 0.0625; B exact.
    CHECK(r.btfz.snr[0] == Approx(10 * std::log10(5.3125 / 1.25)));
    CHECK(r.btfz.snr[1] == Approx(10 * std::log10(37.0)));
    CHECK(std::isinf(r.btfz.snr[2]));
    CHECK(r.btfz.bytes == 1000);
    CHECK(r.btfz.bytes_per_texel == 250.0);
    // One patch: no border between neighbours, so no seam score.
    CHECK(std::isnan(r.btfz.seam_score));
    // Colour: t0 and t3 (clipped) agree; t1 (1.5, 1, 1) against grey, t2 (0.25, 0, 0.25) against grey.
    double u0, v0, u1, v1, u2, v2;
    uv_by_hand(1, 1, 1, u0, v0);
    uv_by_hand(1.5, 1, 1, u1, v1);
    uv_by_hand(0.25, 0, 0.25, u2, v2);
    CHECK(u0 == Approx(0.1978).margin(1e-4));  // D65 white
    CHECK(v0 == Approx(0.4683).margin(1e-4));
    CHECK(r.btfz.colour_samples == 4);
    CHECK(r.btfz.colour_error == Approx((std::hypot(u1 - u0, v1 - v0) + std::hypot(u2 - u0, v2 - v0)) / 4));
    CHECK(r.btfz.colour_error_worst == Approx(r.btfz.colour_error));
    // Weighted by the source luminance: t1 is grey 1 (Y = 1), t2 grey 0.25; t0, t3 add no distance.
    const double Y3 = 0.2126 * 2 + 0.7152 * 1 + 0.0722 * 0.5;
    CHECK(r.btfz.colour_error_weighted ==
          Approx((1.0 * std::hypot(u1 - u0, v1 - v0) + 0.25 * std::hypot(u2 - u0, v2 - v0)) / (0.5 + 1 + 0.25 + Y3)));
    // CIEDE2000 of the renders x / peak: t1 (0.5, 0.5, 0.5) -> (0.75, 0.5, 0.5), t2 (0.125, 0.125,
    // 0.125) -> (0.125, 0, 0.125); both other texels are exact. Mean over the 4 texels.
    auto de = [](double r0, double g0, double b0, double r1, double g1, double b1, bool chroma) {
        const double a[3] = {r0, g0, b0}, b[3] = {r1, g1, b1};
        return engine::ciede2000(engine::lab_of_linear_rgb(a), engine::lab_of_linear_rgb(b), chroma);
    };
    CHECK(r.btfz.delta_e00 == Approx((de(.5, .5, .5, .75, .5, .5, false) + de(.125, .125, .125, .125, 0, .125, false)) / 4));
    CHECK(r.btfz.delta_e00_chroma ==
          Approx((de(.5, .5, .5, .75, .5, .5, true) + de(.125, .125, .125, .125, 0, .125, true)) / 4));
    CHECK(r.btfz.delta_e00 > r.btfz.delta_e00_chroma);
    CHECK(r.btfz.delta_e00_worst == Approx(r.btfz.delta_e00));
    CHECK(r.btfz.nonfinite == 0);
}

TEST_CASE("compare: CIEDE2000 against Sharma, Wu and Dalal's test pairs, and CIELAB of white and grey") {
    // Pairs 1, 2, 3, 7, 17, 18 and 25 of the published test data (Color Res. Appl. 30, 2005, Table 1).
    struct Case { std::array<double, 3> a, b; double de; };
    const Case cases[] = {
        {{50.0000, 2.6772, -79.7751}, {50.0000, 0.0000, -82.7485}, 2.0425},
        {{50.0000, 3.1571, -77.2803}, {50.0000, 0.0000, -82.7485}, 2.8615},
        {{50.0000, 2.8361, -74.0200}, {50.0000, 0.0000, -82.7485}, 3.4412},
        {{50.0000, 0.0000, 0.0000}, {50.0000, -1.0000, 2.0000}, 2.3669},
        {{50.0000, 2.5000, 0.0000}, {73.0000, 25.0000, -18.0000}, 27.1492},
        {{50.0000, 2.5000, 0.0000}, {61.0000, -5.0000, 29.0000}, 22.8977},
        {{60.2574, -34.0099, 36.2677}, {60.4626, -34.1751, 39.4387}, 1.2644},
    };
    for (const Case& c : cases) {
        CHECK(engine::ciede2000(c.a, c.b) == Approx(c.de).margin(1e-4));
        CHECK(engine::ciede2000(c.b, c.a) == Approx(c.de).margin(1e-4));
    }
    // Same lightness: the colour part is the whole difference.
    CHECK(engine::ciede2000(cases[0].a, cases[0].b, true) == Approx(2.0425).margin(1e-4));
    const double white[3] = {1, 1, 1}, grey[3] = {0.18, 0.18, 0.18};
    const auto w = engine::lab_of_linear_rgb(white), g = engine::lab_of_linear_rgb(grey);
    CHECK(w[0] == Approx(100.0));
    CHECK(std::fabs(w[1]) < 1e-9);
    CHECK(std::fabs(w[2]) < 1e-9);
    CHECK(g[0] == Approx(116 * std::cbrt(0.18) - 16));  // 49.5
    CHECK(std::fabs(g[1]) < 1e-9);
    CHECK(engine::ciede2000(w, w) == 0.0);
}

TEST_CASE("compare: chromaticity of the sRGB primaries") {
    double u, v;
    const float red[3] = {1, 0, 0}, blue[3] = {0, 0, 1}, black[3] = {0, 0, 0};
    REQUIRE(engine::chromaticity_uv(red, u, v));
    CHECK(u == Approx(0.4507).margin(2e-4));  // sRGB red x = 0.64, y = 0.33
    CHECK(v == Approx(0.5229).margin(2e-4));
    REQUIRE(engine::chromaticity_uv(blue, u, v));
    CHECK(u == Approx(0.1754).margin(2e-4));  // x = 0.15, y = 0.06
    CHECK(v == Approx(0.1579).margin(2e-4));
    CHECK_FALSE(engine::chromaticity_uv(black, u, v));
}

TEST_CASE("compare: a perturbed synthetic material against an independent PSNR computation") {
    // Decoded here with the Evaluator; peak by sorting every source value (nearest rank).
    auto src = io::open_source("synth:fabric,size=12x10,sampling=small");
    const uint32_t W = 12, H = 10, n = 25;
    // The source itself through an identity material (2 x 2 patches), perturbed per value.
    std::vector<std::vector<float>> S(n * n), D(n * n);
    std::mt19937 rng(3);
    std::normal_distribution<float> noise(0.f, 0.02f);
    for (uint32_t j = 0; j < n * n; ++j) {
        S[j].resize(3 * W * H);
        src->read_image(j % n, j / n, S[j].data());
        D[j] = S[j];
        for (float& x : D[j]) x = half_to_float(float_to_half(x * (1 + noise(rng))));
    }
    const Material m = identity_material(W, H, 2, 2, src->lights(), src->views(), D);
    engine::CompareParams p;
    p.pairs = 40;
    p.seed = 9;
    const engine::CompareResult r = engine::compare(*src, m, p);
    REQUIRE(r.pairs.size() == 40);
    CHECK(std::is_sorted(r.pairs.begin(), r.pairs.end()));
    CHECK(r.pairs == engine::choose_pairs(n * n, 40, 9));
    CHECK(r.pairs != engine::choose_pairs(n * n, 40, 10));
    CHECK(r.btfz.bytes == write_material_memory(m).size());

    const Evaluator ev(m);
    std::vector<float> all;
    for (uint32_t j : r.pairs) all.insert(all.end(), S[j].begin(), S[j].end());
    std::sort(all.begin(), all.end());
    const double peak = all[size_t(std::ceil(0.999 * double(all.size()))) - 1];
    CHECK(r.peak == Approx(peak).epsilon(0));
    double sse = 0;
    for (uint32_t j : r.pairs)
        for (uint32_t y = 0; y < H; ++y)
            for (uint32_t x = 0; x < W; ++x) {
                float c[3];
                ev.rgb(x, y, j % n, j / n, c);
                for (int k = 0; k < 3; ++k) {
                    const double s = std::clamp<double>(S[j][(k * H + y) * W + x], 0, peak);
                    const double d = std::clamp<double>(c[k], 0, peak);
                    sse += (d - s) * (d - s);
                }
            }
    const double psnr = 10 * std::log10(peak * peak / (sse / (3.0 * W * H * 40)));
    CHECK(r.btfz.psnr_rgb == Approx(psnr).epsilon(1e-6));
    CHECK(r.btfz.psnr_rgb > 20);
    // Decoding threads split rows; every figure is the same whatever the split.
    for (uint32_t threads : {1u, 3u}) {
        p.threads = threads;
        const engine::CompareResult q = engine::compare(*src, m, p);
        CHECK(q.btfz.psnr_rgb == r.btfz.psnr_rgb);
        CHECK(q.btfz.seam_score == r.btfz.seam_score);
        CHECK(q.btfz.colour_error == r.btfz.colour_error);
    }
}

TEST_CASE("compare: seam score 0 for a source against itself, large for planted per-patch offsets") {
    auto src = io::open_source("synth:leather,size=30x20,sampling=small");
    engine::PairImages img(*src, uint64_t(1) << 28);
    const auto pairs = engine::choose_pairs(img.pairs(), 30, 1);
    const double peak = engine::source_percentile(img, pairs, 99.9);
    const uint64_t T = img.texels();
    const auto self = engine::measure(img, pairs, peak, 10, 10, 1,
                                      [&](uint32_t, const float* s, float* out) { std::copy(s, s + 3 * T, out); });
    CHECK(self.seam_score == 0.0);
    CHECK(self.seam_source > 0.5);  // a real texture: borders look like the interior
    CHECK(self.seam_source < 2.0);
    CHECK(std::isinf(self.psnr_rgb));
    CHECK(self.colour_error == 0.0);
    CHECK(self.colour_error_weighted == 0.0);
    CHECK(self.delta_e00 == 0.0);

    // Each 10 x 10 patch gets its own brightness step of +-10% of the peak.
    std::vector<float> offset(6);
    for (int q = 0; q < 6; ++q) offset[q] = float((q % 2 ? 0.1 : -0.1) * peak * (1 + 0.3 * q));
    const auto planted = engine::measure(img, pairs, peak, 10, 10, 1, [&](uint32_t, const float* s, float* out) {
        for (uint64_t i = 0; i < 3 * T; ++i) {
            const uint64_t t = i % T, x = t % 30, y = t / 30;
            out[i] = s[i] + offset[x / 10 + 3 * (y / 10)];
        }
    });
    INFO("source " << planted.seam_source << ", decoded " << planted.seam_decoded);
    CHECK(planted.seam_score > 1.0);
    // Flat inside every patch, stepping at borders: infinite seams; flat everywhere: none.
    const auto blocks = engine::measure(img, pairs, peak, 10, 10, 1, [&](uint32_t, const float*, float* out) {
        for (uint64_t i = 0; i < 3 * T; ++i) out[i] = float(peak) * (0.3f + offset[(i % T % 30) / 10 + 3 * (i % T / 300)]);
    });
    CHECK(std::isinf(blocks.seam_decoded));
    const auto flat = engine::measure(img, pairs, peak, 10, 10, 1,
                                      [&](uint32_t, const float*, float* out) { std::fill(out, out + 3 * T, 0.1f); });
    CHECK(flat.seam_decoded == 1.0);
    CHECK(flat.seam_score == Approx(1.0 - self.seam_source));

    // Explicit borders (the ceiling's overlapping patches): the 10 x 10 grid given as borders gives
    // the same figures; borders elsewhere do not see the planted steps; a wrong size is refused.
    auto planted_at = [&](const engine::SeamBorders* b) {
        return engine::measure(img, pairs, peak, 10, 10, 1, [&](uint32_t, const float* s, float* out) {
            for (uint64_t i = 0; i < 3 * T; ++i) {
                const uint64_t t = i % T, x = t % 30, y = t / 30;
                out[i] = s[i] + offset[x / 10 + 3 * (y / 10)];
            }
        }, nullptr, b);
    };
    engine::SeamBorders grid;
    grid.x.assign(29, 0);
    grid.y.assign(19, 0);
    for (uint32_t x = 9; x < 29; x += 10) grid.x[x] = 1;
    grid.y[9] = 1;
    const auto same = planted_at(&grid);
    CHECK(same.seam_score == planted.seam_score);
    CHECK(same.seam_source == planted.seam_source);
    engine::SeamBorders shifted = grid;
    std::fill(shifted.x.begin(), shifted.x.end(), 0);
    std::fill(shifted.y.begin(), shifted.y.end(), 0);
    shifted.x[4] = shifted.x[14] = shifted.x[24] = 1;
    shifted.y[4] = shifted.y[14] = 1;
    CHECK(planted_at(&shifted).seam_score < 0.5 * planted.seam_score);
    engine::SeamBorders wrong = grid;
    wrong.x.pop_back();
    CHECK_THROWS_WITH(planted_at(&wrong), Catch::Contains("30 x 20"));
}

TEST_CASE("compare: the exact percentile of two radix passes equals sorting") {
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-0.2f, 3.f);
    std::vector<std::vector<float>> rgb(6, std::vector<float>(3 * 7 * 5));
    std::vector<float> all;
    for (auto& im : rgb)
        for (float& x : im) all.push_back(x = u(rng));
    std::sort(all.begin(), all.end());
    std::vector<Direction> three{{0.f, 0.f}, {0.5f, 1.f}, {0.9f, 2.f}}, two{{0.f, 0.f}, {0.7f, -1.f}};
    ArraySource src(7, 5, three, two, rgb);
    engine::PairImages img(src, 0);
    CHECK_FALSE(img.caching());
    {
        // Room for two of the six images: the first two read are kept, the rest read each time.
        const engine::PairImages two_kept(src, 2 * 3 * 7 * 5 * 4);
        CHECK_FALSE(two_kept.caching());
        std::vector<float> im(3 * 7 * 5);
        for (uint32_t j : {4u, 1u, 2u}) two_kept.image(j, im.data());
        CHECK(two_kept.source_reads() == 3);
        for (uint32_t j : {4u, 1u}) {
            two_kept.image(j, im.data());
            CHECK(im == rgb[j]);
        }
        CHECK(two_kept.source_reads() == 3);
        two_kept.image(2, im.data());
        CHECK(im == rgb[2]);
        CHECK(two_kept.source_reads() == 4);
    }
    const auto pairs = engine::choose_pairs(6, 0, 1);
    for (double q : {1.0, 50.0, 99.9, 100.0})
        CHECK(engine::source_percentile(img, pairs, q) ==
              all[size_t(std::ceil(q / 100 * double(all.size()) - 1e-9)) - 1]);
}

TEST_CASE("compare: mismatched size, sampling and channels are refused with what differs") {
    auto src = io::open_source("synth:stone,size=20,sampling=small");
    std::vector<std::vector<float>> z(25 * 25, std::vector<float>(3 * 20 * 10, 0.5f));
    const Material wrong_size = identity_material(20, 10, 10, 10, src->lights(), src->views(), z);
    CHECK_THROWS_WITH(engine::compare(*src, wrong_size, {}), Catch::Contains("20 x 20 texels, the .btfz 20 x 10"));
    std::vector<Direction> lights = src->lights();
    lights[3].theta += 0.1f;
    std::vector<std::vector<float>> z2(25 * 25, std::vector<float>(3 * 20 * 20, 0.5f));
    const Material wrong_dir = identity_material(20, 20, 10, 10, lights, src->views(), z2);
    CHECK_THROWS_WITH(engine::compare(*src, wrong_dir, {}), Catch::Contains("light direction 3"));
    const Material fewer = identity_material(20, 20, 10, 10, kOne, src->views(), {z2.begin(), z2.begin() + 25});
    CHECK_THROWS_WITH(engine::compare(*src, fewer, {}), Catch::Contains("25 light directions, the .btfz 1"));
    Material two = identity_material(20, 20, 10, 10, src->lights(), src->views(), z2);
    two.channels.pop_back();
    CHECK_THROWS_WITH(engine::compare(*src, two, {}), Catch::Contains("channels R, G only"));
}

TEST_CASE("compare: non-finite source values are reported with their place") {
    std::vector<float> S(12, 0.5f);
    S[3 + 4] = std::nanf("");  // channel G (c = 1), texel 3 = (1, 1)
    ArraySource src(2, 2, kOne, kOne, {S});
    const Material m = identity_material(2, 2, 2, 2, kOne, kOne, {std::vector<float>(12, 0.5f)});
    CHECK_THROWS_WITH(engine::compare(src, m, {}), Catch::Contains("texel (1, 1), light 0, view 0, channel G"));
}
