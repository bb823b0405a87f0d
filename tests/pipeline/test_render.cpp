// pipeline::render_source and SourceEvaluator (issue 11): the renderer evaluates a source with the
// spec's angular interpolation (section 8.3), so an original and its decoded material are rendered
// identically and differ by the compression error only.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <set>

#include <unistd.h>

#include "btfz/format.hpp"
#include "btfz/interp.hpp"
#include "btfz/io/source.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/pipeline/render.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

// 16 x 16 texels, 7 lights x 7 views (a pole and a ring of 6).
const std::string kSrc = "synth:leather,size=16,sampling=rings:2";

fs::path scratch(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("btfz_render_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

// Nearly lossless: 2x2 patches (196 values per data point), one dictionary, every coefficient kept;
// what remains is fp16 rounding of values and dictionaries.
const Material& lossless_material() {
    static const Material m = [] {
        const auto d = scratch("lossless");
        pipeline::CompressParams p;
        p.default_ensemble = false;
        p.dicts = 1;
        p.patch = {2, 2};
        p.tau = std::array<uint32_t, 3>{196, 196, 196};
        p.early_stop = false;
        p.epsilon = 0;
        const std::string out = (d / "m.btfz").string();
        pipeline::compress(kSrc, out, p);
        return read_material(out);
    }();
    return m;
}

// A source that counts the images read through it.
struct CountingSource : io::Source {
    std::unique_ptr<io::Source> s;
    mutable std::set<std::pair<uint32_t, uint32_t>> read;
    mutable size_t reads = 0;
    explicit CountingSource(const std::string& spec) : s(io::open_source(spec)) {}
    uint32_t width() const override { return s->width(); }
    uint32_t height() const override { return s->height(); }
    const std::vector<Direction>& lights() const override { return s->lights(); }
    const std::vector<Direction>& views() const override { return s->views(); }
    std::string describe() const override { return s->describe(); }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override { s->read_rgb(x0, y0, w, h, out); }
    void read_image(uint32_t l, uint32_t v, float* out) const override {
        ++reads;
        read.insert({l, v});
        s->read_image(l, v, out);
    }
};

pipeline::RenderParams shape_params(const std::string& shape, Direction light, Direction view, uint32_t size) {
    pipeline::RenderParams p;
    p.sampled = false;
    p.shape = shape;
    p.light_dir = light;
    p.view_dir = view;
    p.width = p.height = size;
    p.cpu = true;
    return p;
}

}  // namespace

TEST_CASE("render source: at exactly sampled directions the evaluator gives the source's values", "[pipeline][render]") {
    const auto src = io::open_source(kSrc);
    const uint32_t W = src->width(), H = src->height(), nL = uint32_t(src->lights().size()), nV = uint32_t(src->views().size());
    REQUIRE(nL == 7);
    REQUIRE(nV == 7);
    Preprocess logp;  // log RGB, as the compressor's default
    logp.log = true;
    logp.log_epsilon = 1e-3f;
    Preprocess linear;
    linear.log = false;
    pipeline::SourceEvaluator ev_log(*src, logp), ev_lin(*src, linear);
    std::vector<float> img(size_t(3) * W * H);
    for (uint32_t l = 0; l < nL; ++l)
        for (uint32_t v = 0; v < nV; ++v) {
            src->read_image(l, v, img.data());
            CHECK(ev_log.pairs_at(src->lights()[l], src->views()[v]) == std::vector<std::pair<uint32_t, uint32_t>>{{l, v}});
            for (const auto& [x, y] : {std::pair<uint32_t, uint32_t>{0, 0}, {W - 1, H - 1}, {5, 11}, {13, 2}}) {
                float a[3], b[3], c[3];
                ev_log.rgb_at(x, y, src->lights()[l], src->views()[v], a);
                ev_lin.rgb_at(x, y, src->lights()[l], src->views()[v], b);
                ev_log.rgb(x, y, l, v, c);
                for (int k = 0; k < 3; ++k) {
                    const float want = img[(size_t(k) * H + y) * W + x];
                    CHECK(b[k] == want);  // weights (1, 0): the value itself
                    CHECK(c[k] == want);
                    CHECK(a[k] == Approx(want).epsilon(2e-6).margin(2e-7));  // exp(log(x + eps)) - eps
                }
            }
        }
    // Every pair read once, however often it was asked for.
    CHECK(ev_log.cached_pairs() == size_t(nL) * nV);
}

TEST_CASE("render source: between samples, the spec's nearest-two weights over the four pairs", "[pipeline][render]") {
    const auto src = io::open_source(kSrc);
    const uint32_t W = src->width(), H = src->height();
    Preprocess pre;
    pre.log = true;
    pre.log_epsilon = 0.01f;
    pipeline::SourceEvaluator ev(*src, pre);
    const Direction light{0.45f, 0.7f}, view{0.2f, 3.0f};
    const AngularPair pl = nearest_two(src->lights(), light), pv = nearest_two(src->views(), view);
    REQUIRE(pl.weight[1] > 0.05f);  // really between two samples
    REQUIRE(pv.weight[1] > 0.05f);
    CHECK(ev.pairs_at(light, view).size() == 4);
    std::vector<float> img(size_t(3) * W * H);
    const uint32_t x = 7, y = 9;
    double want[3] = {0, 0, 0};
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            src->read_image(pl.index[a], pv.index[b], img.data());
            for (int k = 0; k < 3; ++k) want[k] += double(pl.weight[a]) * pv.weight[b] * std::log(img[(size_t(k) * H + y) * W + x] + 0.01);
        }
    float got[3];
    ev.rgb_at(x, y, light, view, got);
    for (int k = 0; k < 3; ++k) CHECK(got[k] == Approx(std::exp(want[k]) - 0.01).epsilon(1e-5));
}

TEST_CASE("render source: a plane seen from above equals the decoded render up to compression error", "[pipeline][render]") {
    const Material& m = lossless_material();
    const auto src = io::open_source(kSrc);
    REQUIRE(m.width == src->width());
    // Sampled error of the file itself, the yardstick: all pairs of the source against the decoded.
    double worst_sampled = 1e9;
    for (uint32_t l = 0; l < m.lights.size(); l += 3)
        for (uint32_t v = 0; v < m.views.size(); v += 3) {
            pipeline::RenderParams sp;
            sp.light = l;
            sp.view = v;
            sp.cpu = true;
            const auto dec = pipeline::render(m, sp), ref = pipeline::render_source(*src, m.pre, sp);
            worst_sampled = std::min(worst_sampled, pipeline::image_figures(dec.rgb, ref.rgb).psnr_db);
        }
    INFO("worst sampled PSNR " << worst_sampled);
    REQUIRE(worst_sampled > 40);  // nearly lossless

    for (const Direction light : {Direction{0, 0}, Direction{0.5f, 1.0f}}) {
        // Seen from above: the plane's frame is the world's, so every pixel has the same local
        // directions; the light at 0 is the table's pole (one pair), at (0.5, 1.0) between the pole
        // and the ring (two pairs).
        const auto p = shape_params("plane", light, Direction{0, 0}, 40);
        const auto dec = pipeline::render(m, p);
        const auto ref = pipeline::render_source(*src, m.pre, p);
        REQUIRE(dec.width == 40);
        REQUIRE(ref.rgb.size() == dec.rgb.size());
        CHECK(ref.covered == dec.covered);  // the same pixels see the surface
        size_t lit = 0;
        for (uint8_t c : dec.covered) lit += c;
        CHECK(lit == 26 * 26);  // [-1, 1] of [-1.5, 1.5] on 40 pixels
        CHECK(ref.source_pairs == (light.theta == 0 ? 1u : 2u));  // the view is the pole: one view
        const auto f = pipeline::image_figures(dec.rgb, ref.rgb, &dec.covered);
        INFO("plane PSNR " << f.psnr_db << " dB, light theta " << light.theta);
        CHECK(f.psnr_db > worst_sampled - 3);
        // The background is black in both and does not count.
        const auto all = pipeline::image_figures(dec.rgb, ref.rgb);
        CHECK(all.rmse < f.rmse);
        for (size_t i = 0; i < dec.covered.size(); ++i)
            if (!dec.covered[i]) CHECK(ref.rgb[i] == 0.f);
    }
    // A sphere: many pairs, each read once, the same agreement.
    CountingSource counted(kSrc);
    const auto p = shape_params("sphere", Direction{0.6f, 0.5f}, Direction{0.4f, 2.0f}, 48);
    const auto ref = pipeline::render_source(counted, m.pre, p);
    const auto dec = pipeline::render(m, p);
    CHECK(ref.covered == dec.covered);
    CHECK(ref.source_pairs > 4);
    CHECK(counted.reads == ref.source_pairs);
    CHECK(counted.read.size() == counted.reads);
    CHECK(pipeline::image_figures(dec.rgb, ref.rgb, &dec.covered).psnr_db > worst_sampled - 3);
}

TEST_CASE("render source: more images than the limit are refused before any is read", "[pipeline][render]") {
    CountingSource counted(kSrc);
    auto p = shape_params("sphere", Direction{0.6f, 0.5f}, Direction{0.4f, 2.0f}, 48);
    const uint64_t image = 3ull * 16 * 16 * sizeof(float);
    p.source_cache_bytes = 3 * image;
    try {
        pipeline::render_source(counted, Preprocess{}, p);
        FAIL("no refusal");
    } catch (const pipeline::InputError& e) {
        const std::string msg = e.what();
        INFO(msg);
        CHECK(msg.find("synth:leather") != std::string::npos);
        CHECK(msg.find("light/view images of 16x16 texels") != std::string::npos);
        CHECK(msg.find("above the limit of 9216 bytes") != std::string::npos);
    }
    CHECK(counted.reads == 0);
    // The evaluator alone: the pair that would go past the limit is refused, the others still work.
    pipeline::SourceEvaluator ev(counted, Preprocess{}, 2 * image);
    float c[3];
    ev.rgb(0, 0, 0, 0, c);
    ev.rgb(1, 1, 1, 0, c);
    ev.rgb(2, 2, 0, 0, c);
    CHECK_THROWS_AS(ev.rgb(0, 0, 2, 2, c), pipeline::InputError);
    CHECK(ev.cached_pairs() == 2);
    CHECK_THROWS_AS(ev.rgb(16, 0, 0, 0, c), std::out_of_range);
    // A sampled render reads exactly its pair; outside the tables names the parameter.
    pipeline::RenderParams sp;
    sp.light = 3;
    sp.view = 5;
    counted.reads = 0;
    CHECK(pipeline::render_source(counted, Preprocess{}, sp).source_pairs == 1);
    CHECK(counted.reads == 1);
    sp.view = 7;
    CHECK_THROWS_AS(pipeline::render_source(counted, Preprocess{}, sp), pipeline::ParamError);
}

TEST_CASE("render crop: the window's pixels and coverage, refusals naming the window", "[pipeline][render]") {
    pipeline::RenderResult r;
    r.width = 4;
    r.height = 3;
    r.source_pairs = 2;
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 12; ++i) r.rgb.push_back(float(100 * c + i));
    for (int i = 0; i < 12; ++i) r.covered.push_back(uint8_t(i % 3 == 0));
    const pipeline::RenderResult o = pipeline::crop(r, 1, 1, 2, 2);
    CHECK(o.width == 2);
    CHECK(o.height == 2);
    CHECK(o.source_pairs == 2);
    // Texels (1, 1), (2, 1), (1, 2), (2, 2): indices 5, 6, 9, 10 of each plane.
    CHECK(o.rgb == std::vector<float>{5, 6, 9, 10, 105, 106, 109, 110, 205, 206, 209, 210});
    CHECK(o.covered == std::vector<uint8_t>{0, 1, 1, 0});
    CHECK(pipeline::crop(r, 0, 0, 4, 3).rgb == r.rgb);
    CHECK(pipeline::crop(r, 3, 2, 1, 1).rgb == std::vector<float>{11, 111, 211});  // the last texel
    for (auto w : {std::array<uint32_t, 4>{4, 0, 1, 1}, {0, 0, 5, 1}, {0, 2, 1, 2}, {0, 0, 0, 1}}) {
        CHECK_THROWS_AS(pipeline::crop(r, w[0], w[1], w[2], w[3]), pipeline::ParamError);
        CHECK_THROWS_WITH(pipeline::crop(r, w[0], w[1], w[2], w[3]), Catch::Contains("inside the 4 x 3 image"));
    }
}
