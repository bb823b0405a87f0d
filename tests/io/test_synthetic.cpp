// Synthetic presets: determinism, independence of region and size, differences between presets,
// self-shadowing in cavities, and the synth: command-line form.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "btfz/io/directions.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/io/synth_spec.hpp"
#include "btfz/io/synthetic.hpp"

using namespace btfz;
using namespace btfz::io;

namespace {
std::vector<float> region(const Source& s, int64_t x0, int64_t y0, uint32_t w, uint32_t h) {
    std::vector<float> out(size_t(3) * w * h * s.lights().size() * s.views().size());
    s.read_rgb(x0, y0, w, h, out.data());
    return out;
}
std::vector<float> image(const Source& s, uint32_t l, uint32_t v) {
    std::vector<float> out(size_t(3) * s.width() * s.height());
    s.read_image(l, v, out.data());
    return out;
}
double rel_diff(const std::vector<float>& a, const std::vector<float>& b) {
    double d = 0, n = 0;
    for (size_t i = 0; i < a.size(); ++i) { d += double(a[i] - b[i]) * (a[i] - b[i]); n += double(a[i]) * a[i] + double(b[i]) * b[i]; }
    return std::sqrt(d / std::max(n, 1e-30));
}
}  // namespace

TEST_CASE("synth: deterministic for a seed, different across seeds", "[io][synth]") {
    for (const auto& p : synthetic_presets()) {
        INFO(p);
        const auto a = open_source("synth:" + p + ",size=32,seed=7");
        const auto b = open_source("synth:" + p + ",size=32,seed=7");
        const auto c = open_source("synth:" + p + ",size=32,seed=8");
        const auto ra = region(*a, 3, 5, 10, 10);
        CHECK(ra == region(*b, 3, 5, 10, 10));
        CHECK(rel_diff(ra, region(*c, 3, 5, 10, 10)) > 0.02);
        for (float x : ra) REQUIRE((std::isfinite(x) && x >= 0));
    }
}

TEST_CASE("synth: a texel's values do not depend on the region read or the material size", "[io][synth]") {
    const auto small = open_source("synth:stone,size=64x48,sampling=small,seed=3");
    const auto big = open_source("synth:stone,size=200,sampling=small,seed=3");
    const size_t pairs = 25 * 25;
    const auto r1 = region(*small, 20, 10, 10, 10);
    const auto r2 = region(*small, 18, 8, 16, 14);
    const auto r3 = region(*big, 20, 10, 10, 10);
    double worst = 0;
    for (size_t c = 0; c < 3; ++c)
        for (size_t p = 0; p < pairs; ++p)
            for (uint32_t y = 0; y < 10; ++y)
                for (uint32_t x = 0; x < 10; ++x) {
                    const float a = r1[((c * pairs + p) * 10 + y) * 10 + x];
                    const float b = r2[((c * pairs + p) * 14 + y + 2) * 16 + x + 2];
                    const float d = r3[((c * pairs + p) * 10 + y) * 10 + x];
                    worst = std::max({worst, double(std::abs(a - b)), double(std::abs(a - d))});
                }
    CHECK(worst == 0);  // bit-identical: values are a function of the texel only
    // Edge patches: texels left of the image repeat column 0.
    const auto e = region(*small, -3, 0, 4, 2);
    for (size_t c = 0; c < 3; ++c)
        for (size_t p = 0; p < pairs; p += 31)
            for (uint32_t y = 0; y < 2; ++y)
                for (uint32_t x = 0; x < 3; ++x)
                    CHECK(e[((c * pairs + p) * 2 + y) * 4 + x] == e[((c * pairs + p) * 2 + y) * 4 + 3]);
    // read_image is the same data as read_rgb.
    const auto img = image(*small, 17, 9);
    for (size_t c = 0; c < 3; ++c)
        for (uint32_t y = 0; y < 10; ++y)
            for (uint32_t x = 0; x < 10; ++x)
                CHECK(img[(c * 48 + 10 + y) * 64 + 20 + x] == r1[((c * pairs + 9 * 25 + 17) * 10 + y) * 10 + x]);
}

TEST_CASE("synth: presets look and behave differently", "[io][synth]") {
    const auto& names = synthetic_presets();
    REQUIRE(names.size() >= 4);
    const auto dirs = small_directions();
    // Overhead view, overhead light, and a grazing light from two azimuths 90 degrees apart.
    uint32_t graze_a = 0, graze_b = 0;
    for (uint32_t i = 0; i < dirs.size(); ++i)
        if (std::abs(dirs[i].theta - 72 * M_PI / 180) < 1e-3) { if (!graze_a) graze_a = i; }
    for (uint32_t i = graze_a; i < dirs.size(); ++i)
        if (std::abs(std::remainder(dirs[i].phi - dirs[graze_a].phi - M_PI / 2, 2 * M_PI)) < 0.5) graze_b = i;
    REQUIRE(graze_a > 0);
    REQUIRE(graze_b > 0);
    std::vector<std::vector<float>> imgs;
    for (const auto& n : names) {
        const auto s = open_source("synth:" + n + ",size=48");
        std::vector<float> all = image(*s, 0, 0);
        const auto g = image(*s, graze_a, 7);
        all.insert(all.end(), g.begin(), g.end());
        imgs.push_back(all);
    }
    for (size_t i = 0; i < names.size(); ++i)
        for (size_t j = i + 1; j < names.size(); ++j) {
            INFO(names[i] << " vs " << names[j]);
            CHECK(rel_diff(imgs[i], imgs[j]) > 0.3);
        }
    // Brushed metal is anisotropic: its highlight depends on the light's azimuth far more than leather's.
    auto azimuth_change = [&](const std::string& n) {
        const auto s = open_source("synth:" + n + ",size=48");
        // View opposite each light (mirror direction) catches the specular lobe.
        auto mirror = [&](uint32_t l) {
            uint32_t best = 0;
            double bd = -2;
            for (uint32_t v = 0; v < dirs.size(); ++v) {
                const double d = std::cos(dirs[v].theta - dirs[l].theta) * std::cos(dirs[v].phi - dirs[l].phi - M_PI);
                if (d > bd) { bd = d; best = v; }
            }
            return best;
        };
        const auto a = image(*s, graze_a, mirror(graze_a)), b = image(*s, graze_b, mirror(graze_b));
        double sa = 0, sb = 0;
        for (size_t i = 0; i < a.size(); ++i) { sa += a[i]; sb += b[i]; }
        return std::abs(std::log(sa / sb));
    };
    CHECK(azimuth_change("brushed_metal") > 3 * azimuth_change("leather"));
}

TEST_CASE("synth: self-shadowing darkens cavities under grazing light", "[io][synth]") {
    const auto dirs = small_directions();
    uint32_t graze = 0;
    for (uint32_t i = 0; i < dirs.size(); ++i)
        if (dirs[i].theta > 1.2f) { graze = i; break; }
    REQUIRE(graze > 0);
    SynthParams p = parse_synth_spec("synth:stone,size=64,seed=2");
    SyntheticSource lit(p);
    p.shadows = false;
    SyntheticSource unshadowed(p);
    // Texels sorted by height: the lowest fifth are cavities, the highest fifth are tops.
    std::vector<std::pair<float, uint32_t>> hs;
    for (uint32_t y = 0; y < 64; ++y)
        for (uint32_t x = 0; x < 64; ++x) hs.emplace_back(lit.surface_height(x, y), y * 64 + x);
    std::sort(hs.begin(), hs.end());
    const auto with = image(lit, graze, 0), without = image(unshadowed, graze, 0);
    auto mean_ratio = [&](size_t from, size_t to) {
        double a = 0, b = 0;
        for (size_t i = from; i < to; ++i)
            for (int c = 0; c < 3; ++c) { a += with[c * 4096 + hs[i].second]; b += without[c * 4096 + hs[i].second]; }
        return a / b;
    };
    const double cavities = mean_ratio(0, hs.size() / 5), tops = mean_ratio(hs.size() * 4 / 5, hs.size());
    CHECK(cavities < 0.5);
    CHECK(tops > 0.8);
    // Overhead light casts no shadows.
    const auto o1 = image(lit, 0, 0), o2 = image(unshadowed, 0, 0);
    CHECK(rel_diff(o1, o2) < 1e-6);
}

TEST_CASE("synth: 64x64 small material streams in a few seconds", "[io][synth]") {
    const auto s = open_source("synth:fabric,size=64");
    const Preprocess pre = compute_statistics(*s, PreprocessOptions{});
    PatchStream ps(*s, pre, 10, 10);
    std::vector<float> y(ps.shape().size() * 7), u(y.size()), v(y.size());
    const auto t0 = std::chrono::steady_clock::now();
    for (uint32_t p = 0; p < ps.patch_count(); p += 7) ps.read(p, 7, y.data(), u.data(), v.data());
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(ps.patch_count() == 49);
    CHECK(secs < 5.0);
}

TEST_CASE("synth: the command-line form and its errors", "[io][synth][bad]") {
    const auto p = parse_synth_spec("synth:leather,size=64x48,sampling=ubo2014,seed=12");
    CHECK(p.width == 64);
    CHECK(p.height == 48);
    CHECK(p.lights.size() == 151);
    CHECK(p.seed == 12);
    CHECK(parse_synth_spec("synth:stone").lights.size() == 25);
    CHECK(parse_synth_spec("synth:stone,sampling=rings:4").lights.size() == 37);
    CHECK_THROWS_WITH(open_source("synth:velvet"), Catch::Contains("unknown preset 'velvet'") && Catch::Contains("leather"));
    CHECK_THROWS_WITH(open_source("synth:stone,colour=red"), Catch::Contains("unknown key 'colour'"));
    CHECK_THROWS_WITH(open_source("synth:stone,size=0"), Catch::Contains("key 'size'"));
    CHECK_THROWS_WITH(open_source("synth:stone,size=12x"), Catch::Contains("key 'size'"));
    CHECK_THROWS_WITH(open_source("synth:stone,sampling=dome"), Catch::Contains("key 'sampling'"));
    CHECK_THROWS_WITH(open_source("synth:stone,seed=-1"), Catch::Contains("key 'seed'"));
    CHECK_THROWS_WITH(open_source("synth:stone,size"), Catch::Contains("key=value"));
    CHECK(parse_synth_spec("synth:fabric,scale=1.17").scale == 1.17);
    CHECK(parse_synth_spec("synth:fabric").scale == 1);
    for (const char* bad : {"0.2", "17", "nan", "inf", "1.5x", "", "-2"})
        CHECK_THROWS_WITH(open_source(std::string("synth:fabric,scale=") + bad), Catch::Contains("key 'scale'"));
    SynthParams q = parse_synth_spec("synth:fabric");
    q.scale = std::nan("");
    CHECK_THROWS_WITH(SyntheticSource(q), Catch::Contains("scale"));
    CHECK_THROWS_WITH(open_source("/nonexistent/x.btf"), Catch::Contains("/nonexistent/x.btf"));
}

TEST_CASE("synth: scale stretches the pattern, and 1 is the preset's own", "[io][synth]") {
    SynthParams p = parse_synth_spec("synth:fabric,size=48,seed=3");
    const SyntheticSource plain(p);
    p.scale = 1;
    const SyntheticSource one(p);
    p.scale = 2;
    const SyntheticSource twice(p);
    p.scale = 1.17;
    const SyntheticSource odd(p);
    CHECK(twice.describe().find("scale 2") != std::string::npos);
    CHECK(plain.describe().find("scale") == std::string::npos);
    // The material at (2x, 2y) of the doubled pattern is the preset's at (x, y), height for height.
    for (int64_t y = 0; y < 24; ++y)
        for (int64_t x = 0; x < 24; ++x) {
            REQUIRE(twice.surface_height(2 * x, 2 * y) == plain.surface_height(x, y));
            REQUIRE(one.surface_height(x, y) == plain.surface_height(x, y));
        }
    // Fabric's weave repeats every 8 texels along x at scale 1, every 9.36 at 1.17: the row's
    // autocorrelation peaks at lag 8 for the one and at 9 or 10 for the other.
    auto best_lag = [](const SyntheticSource& s) {
        std::vector<double> h(400);
        for (int64_t x = 0; x < 400; ++x) h[size_t(x)] = s.surface_height(x, 5);
        double mean = 0;
        for (double v : h) mean += v / 400;
        int best = 0;
        double best_c = -1e30;
        for (int lag = 6; lag <= 12; ++lag) {
            double c = 0;
            for (size_t i = 0; i + lag < h.size(); ++i) c += (h[i] - mean) * (h[i + lag] - mean);
            c /= double(h.size() - lag);
            if (c > best_c) { best_c = c; best = lag; }
        }
        return best;
    };
    CHECK(best_lag(plain) == 8);
    const int lag = best_lag(odd);
    CHECK((lag == 9 || lag == 10));
    // Images are rendered from the same material: a scaled source still reads whole images.
    std::vector<float> img(size_t(3) * 48 * 48);
    odd.read_image(0, 0, img.data());
    double sum = 0;
    for (float v : img) sum += v;
    CHECK(std::isfinite(sum));
    CHECK(sum > 0);
}

TEST_CASE("directions: UBO2014 rings and table validation", "[io][directions]") {
    const auto u = ubo2014_directions();
    REQUIRE(u.size() == 151);
    CHECK(u[0].theta == 0.f);
    CHECK(u[1].theta == Approx(11 * M_PI / 180));
    CHECK(u[1].phi == Approx(15 * M_PI / 180));
    CHECK(u[150].theta == Approx(75 * M_PI / 180));
    for (const auto& d : u) CHECK((d.phi > -M_PI - 1e-6 && d.phi <= M_PI + 1e-6));
    CHECK_NOTHROW(validate_directions(u, "ubo"));
    auto dup = u;
    dup[40] = dup[3];
    CHECK_THROWS_WITH(validate_directions(dup, "tbl"), Catch::Contains("tbl: direction 40") && Catch::Contains("duplicates direction 3"));
    auto low = u;
    low[5].theta = 1.7f;
    CHECK_THROWS_WITH(validate_directions(low, "tbl"), Catch::Contains("direction 5") && Catch::Contains("below the horizon"));
}

TEST_CASE("synth: any direction set, validated", "[io][synth][bad]") {
    SynthParams p;
    p.preset = "fabric";
    p.width = 7;
    p.height = 5;
    p.lights = {{0.1f, 0.3f}, {0.8f, -2.f}, {1.3f, 2.9f}};
    p.views = {{0.f, 0.f}, {1.0f, 1.f}};
    const SyntheticSource s(p);
    std::vector<float> out(3 * 7 * 5 * 3 * 2);
    s.read_rgb(0, 0, 7, 5, out.data());
    // A texel does not depend on which other directions are in the table.
    SynthParams q = p;
    q.lights = {{0.1f, 0.3f}};
    q.views = {{0.f, 0.f}};
    const SyntheticSource one(q);
    std::vector<float> o1(3 * 7 * 5);
    one.read_rgb(0, 0, 7, 5, o1.data());
    for (int c = 0; c < 3; ++c)
        for (int t = 0; t < 35; ++t) CHECK(o1[c * 35 + t] == out[(c * 6 + 0) * 35 + t]);
    p.lights.push_back(p.lights[1]);
    CHECK_THROWS_WITH(SyntheticSource(p), Catch::Contains("synth: light directions") && Catch::Contains("duplicates direction 1"));
    p.lights.pop_back();
    p.views[1].theta = 2.f;
    CHECK_THROWS_WITH(SyntheticSource(p), Catch::Contains("synth: view directions") && Catch::Contains("below the horizon"));
    p.views[1].theta = 1.f;
    p.width = 0;
    CHECK_THROWS_WITH(SyntheticSource(p), Catch::Contains("size"));
}
