// Pre-processing (SparseBTF supplement; spec section 8.2): statistics of the streaming pass against a direct
// computation, forward/inverse agreement, the patch stream's layout.
#include <catch2/catch.hpp>

#include <cmath>

#include "btfz/colour.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;
using namespace btfz::io;

TEST_CASE("preprocess: streamed statistics equal a direct computation", "[io][pre]") {
    const auto s = open_source("synth:leather,size=23x17,sampling=rings:2");
    const uint32_t nL = 7, nV = 7, W = 23, H = 17;
    const Preprocess pre = compute_statistics(*s, PreprocessOptions{});
    REQUIRE(pre.mean.size() == nL * nV);
    std::vector<float> img(3 * W * H);
    for (uint32_t v = 0; v < nV; v += 3)
        for (uint32_t l = 0; l < nL; l += 2) {
            s->read_image(l, v, img.data());
            double sum = 0, sum2 = 0;
            for (uint32_t t = 0; t < W * H; ++t) {
                // By the formulas of section 2, in double precision.
                double lg[3];
                for (int c = 0; c < 3; ++c) lg[c] = std::log(double(img[c * W * H + t]) + 1e-5);
                const double yuv[3] = {0.299 * lg[0] + 0.587 * lg[1] + 0.114 * lg[2],
                                       -0.14713 * lg[0] - 0.28886 * lg[1] + 0.436 * lg[2],
                                       0.615 * lg[0] - 0.51499 * lg[1] - 0.10001 * lg[2]};
                for (double c : yuv) { sum += c; sum2 += c * c; }
            }
            const double n = 3.0 * W * H, mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
            // The encoder's forward matrix is the exact inverse of the decoders' (preprocess.cpp), which
            // differs from the rounded forward constants used here by < 3e-5 per coefficient.
            CHECK(pre.mean[l + nL * v] == Approx(mean).epsilon(1e-4));
            CHECK(pre.stddev[l + nL * v] == Approx(sd).epsilon(1e-4));
        }
}

TEST_CASE("preprocess: forward then inverse agrees within 1e-6, every switch combination", "[io][pre]") {
    const auto s = open_source("synth:brushed_metal,size=16,sampling=rings:2");
    const uint32_t nL = 7, nV = 7, w = 10, h = 10;
    std::vector<float> block(3 * w * h * nL * nV);
    s->read_rgb(3, 2, w, h, block.data());
    for (int mask = 0; mask < 8; ++mask) {
        PreprocessOptions opt;
        opt.log = mask & 1;
        opt.yuv = mask & 2;
        opt.normalize = mask & 4;
        INFO("log " << opt.log << " yuv " << opt.yuv << " normalize " << opt.normalize);
        const Preprocess pre = compute_statistics(*s, opt);
        CHECK(pre.log == opt.log);
        CHECK(pre.yuv == opt.yuv);
        CHECK(pre.normalize == opt.normalize);
        auto t = block;
        forward(pre, nL, nV, w * h, t.data());
        if (mask) CHECK(t != block);
        inverse(pre, nL, nV, w * h, t.data());
        double worst = 0;
        for (size_t i = 0; i < t.size(); ++i) worst = std::max(worst, std::abs(double(t[i]) - block[i]) / std::max(1.0, double(std::abs(block[i]))));
        CHECK(worst < 1e-6);
    }
}

TEST_CASE("preprocess: ratio chroma is f(Y), U / (Y + e), V / (Y + e) and inverts", "[io][pre]") {
    const auto s = open_source("synth:leather,size=16,sampling=rings:2");
    const uint32_t nL = 7, nV = 7, w = 10, h = 10;
    std::vector<float> block(3 * w * h * nL * nV);
    s->read_rgb(3, 2, w, h, block.data());
    const uint64_t stride = uint64_t(nL) * nV * w * h;
    for (int lg = 0; lg < 2; ++lg) {
        PreprocessOptions opt;
        opt.log = lg;
        opt.ratio_chroma = true;
        opt.normalize = false;
        const Preprocess pre = compute_statistics(*s, opt);
        CHECK(pre.ratio_chroma);
        auto t = block;
        forward(pre, nL, nV, w * h, t.data());
        // By hand for every sample: BT.601 of linear RGB, then the ratios.
        double worst_fwd = 0;
        for (uint64_t i = 0; i < stride; ++i) {
            const double r = block[i], g = block[i + stride], b = block[i + 2 * stride];
            const double Y = 0.299 * r + 0.587 * g + 0.114 * b, U = -0.14713 * r - 0.28886 * g + 0.436 * b,
                         V = 0.615 * r - 0.51499 * g - 0.10001 * b, d = Y + 1e-5;
            const double want[3] = {lg ? std::log(d) : Y, U / d, V / d};
            for (int c = 0; c < 3; ++c)
                worst_fwd = std::max(worst_fwd, std::abs(t[i + c * stride] - want[c]) / std::max(1.0, std::abs(want[c])));
        }
        CHECK(worst_fwd < 1e-4);  // the rounded forward constants against the exact inverse (< 3e-5 each)
        inverse(pre, nL, nV, w * h, t.data());
        double worst = 0;
        for (size_t i = 0; i < t.size(); ++i)
            worst = std::max(worst, std::abs(double(t[i]) - block[i]) / std::max(1.0, double(std::abs(block[i]))));
        CHECK(worst < 2e-6);
    }
    // A luminance error leaves the chromaticity alone: scale channel 0's d by 1.5.
    Preprocess pre;
    pre.log = false;
    pre.normalize = false;
    pre.ratio_chroma = true;
    const float rgb[3] = {0.4f, 0.3f, 0.2f};
    float c[3], a[3], b[3];
    rgb_to_log_channels(pre, rgb, c);
    log_channels_to_rgb(pre, c, a);
    c[0] = 1.5f * (c[0] + pre.log_epsilon) - pre.log_epsilon;
    log_channels_to_rgb(pre, c, b);
    for (int i = 0; i < 3; ++i) {
        CHECK(a[i] == Approx(rgb[i]).epsilon(1e-4));
        CHECK(b[i] == Approx(1.5 * a[i]).epsilon(1e-4));
    }
    PreprocessOptions bad;
    bad.ratio_chroma = true;
    bad.yuv = false;
    CHECK_THROWS_WITH(compute_statistics(*s, bad), Catch::Contains("ratio chroma needs the YUV"));
}

TEST_CASE("preprocess: patch stream data points, normalised statistics", "[io][pre]") {
    const auto s = open_source("synth:stone,size=40x30,sampling=rings:2");
    const Preprocess pre = compute_statistics(*s, PreprocessOptions{});
    PatchStream ps(*s, pre, 10, 10);
    REQUIRE(ps.patch_count() == 12);
    const Shape sh = ps.shape();
    REQUIRE(sh == Shape{10, 10, 7, 7});
    std::vector<float> c[3];
    for (auto& v : c) v.resize(sh.size() * 12);
    ps.read(0, 12, c[0].data(), c[1].data(), c[2].data());
    // Over the whole (exactly tiled) image each pair's normalised values have mean 0 and std 1.
    for (uint32_t j = 0; j < 49; j += 5) {
        const uint32_t l = j % 7, v = j / 7;
        double sum = 0, sum2 = 0;
        for (uint32_t p = 0; p < 12; ++p)
            for (uint32_t i2 = 0; i2 < 10; ++i2)
                for (uint32_t i1 = 0; i1 < 10; ++i1)
                    for (int ch = 0; ch < 3; ++ch) {
                        const double x = c[ch][p * sh.size() + sh.index(i1, i2, l, v)];
                        sum += x; sum2 += x * x;
                    }
        const double n = 3.0 * 1200;
        CHECK(sum / n == Approx(0).margin(1e-4));
        CHECK(std::sqrt(sum2 / n - (sum / n) * (sum / n)) == Approx(1).epsilon(1e-4));
    }
    // Patch 5 = (px 1, py 1): element (i1, i2, l, v) is texel (10 + i1, 10 + i2) through forward_sample.
    std::vector<float> img(3 * 40 * 30);
    s->read_image(4, 6, img.data());
    for (uint32_t i2 = 0; i2 < 10; i2 += 3)
        for (uint32_t i1 = 0; i1 < 10; i1 += 2) {
            const uint32_t t = (10 + i2) * 40 + 10 + i1;
            const float rgb[3] = {img[t], img[1200 + t], img[2400 + t]};
            float e[3];
            forward_sample(pre, 4 + 7 * 6, rgb, e);
            for (int ch = 0; ch < 3; ++ch) CHECK(c[ch][5 * sh.size() + sh.index(i1, i2, 4, 6)] == Approx(e[ch]).margin(1e-5));
        }
    Preprocess wrong = pre;
    wrong.mean.pop_back();
    CHECK_THROWS_WITH(PatchStream(*s, wrong, 10, 10), Catch::Contains("statistics"));
    CHECK_THROWS(ps.read(10, 3, c[0].data(), nullptr, nullptr));
}
