// Budgeted compression (issue 8, "Budgets, not taus"): the global allocation keeps the largest
// weighted s^2 over all patches and channels, the file never exceeds the budget and lands close to
// it, the error it reports is the error of the decoded file, and more bytes give less error.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "btfz/colour.hpp"
#include "btfz/engine/budget.hpp"
#include "btfz/engine/compress.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;

namespace {

// A material with one membership per patch and the given coefficient lists (values as written,
// locations 0, 1, 2, ...) per channel and patch; random orthonormal dictionaries.
Material hand_pool(const std::vector<std::vector<std::vector<float>>>& lists, uint32_t tau) {
    Material m;
    m.width = 4 * uint32_t(lists[0].size());
    m.height = 2;
    m.m1 = 4;
    m.m2 = 2;
    m.lights = {Direction{0, 0}, Direction{0.5f, 1}};
    m.views = {Direction{0, 0}};
    m.pre.normalize = false;
    m.K = 1;
    const Shape s = m.shape();
    for (size_t c = 0; c < lists.size(); ++c) {
        SparseChannel ch;
        ch.name = "YUV"[c];
        ch.tau = tau;
        ch.ensemble = engine::random_orthonormal_ensemble(1, s, 7 + c);
        for (const auto& l : lists[c]) {
            ch.membership.push_back(0);
            ch.counts.push_back(uint16_t(l.size()));
            for (size_t i = 0; i < l.size(); ++i) {
                ch.locations.push_back(uint32_t(i));
                ch.values.push_back(float_to_half(l[i]));
            }
        }
        m.channels.push_back(ch);
    }
    return m;
}

std::vector<uint16_t> counts_of(const Material& m, size_t c) { return m.channels[c].counts; }

struct Small {
    std::unique_ptr<io::Source> src;
    Preprocess pre;
    std::unique_ptr<io::PatchStream> stream;
    std::vector<engine::ChannelPlan> plan;
    Material pool;

    // 14 x 11 texels in 5 x 4 patches: 3 x 3 patches, the right column and bottom row partly outside.
    explicit Small(uint32_t tau_max) {
        src = io::open_source("synth:leather,size=14x11,sampling=small,seed=3");
        pre = io::compute_statistics(*src, io::PreprocessOptions{});
        stream = std::make_unique<io::PatchStream>(*src, pre, 5, 4);
        const Shape shape = stream->shape();
        for (uint32_t c = 0; c < 3; ++c) {
            engine::ChannelPlan cp;
            cp.name = "YUV"[c];
            cp.slot = c;
            cp.ensemble = engine::random_orthonormal_ensemble(2, shape, 20 + c);
            cp.params.tau = tau_max;
            cp.params.epsilon = 1e-6f;
            plan.push_back(cp);
        }
        pool.width = src->width();
        pool.height = src->height();
        pool.m1 = 5;
        pool.m2 = 4;
        pool.lights = src->lights();
        pool.views = src->views();
        pool.pre = pre;
        pool.K = 2;
        pool.channels = engine::compress_patches([] { return engine::make_reference_kernels(); },
                                                 stream->patch_count(), shape, reader(), plan, 9);
    }
    engine::PatchReader reader() const {
        return [this](uint32_t first, uint32_t count, float* const out[3]) {
            stream->read(first, count, out[0], out[1], out[2]);
        };
    }
};

}  // namespace

TEST_CASE("budget: channel weights are the squared RGB error of a unit error in each channel") {
    Preprocess pre;
    const auto w = engine::log_rgb_channel_weights(pre);
    // By hand: Y -> (1, 1, 1); U -> (0, -0.39465, 2.03211); V -> (1.13983, -0.58060, 0).
    CHECK(w[0] == Approx(3.0));
    CHECK(w[1] == Approx(0.1557486 + 4.1294711).epsilon(1e-6));
    CHECK(w[2] == Approx(1.2992124 + 0.3370964).epsilon(1e-6));
    // The same through the decoder's own inverse transform.
    for (int c = 0; c < 3; ++c) {
        float e[3] = {0, 0, 0}, rgb[3];
        e[c] = 1;
        yuv_to_rgb(e, rgb);
        CHECK(double(rgb[0]) * rgb[0] + double(rgb[1]) * rgb[1] + double(rgb[2]) * rgb[2] == Approx(w[c]).epsilon(1e-6));
    }
    pre.yuv = false;
    CHECK(engine::log_rgb_channel_weights(pre) == std::array<double, 3>{1, 1, 1});
}

TEST_CASE("budget: inside fraction of edge patches") {
    Material m;
    m.width = 14;
    m.height = 11;
    m.m1 = 5;
    m.m2 = 4;
    const auto f = engine::inside_fraction(m);
    REQUIRE(f.size() == 9);
    CHECK(f[0] == Approx(1.0));
    CHECK(f[2] == Approx(16.0 / 20));  // 4 x 4 of 5 x 4 texels
    CHECK(f[6] == Approx(15.0 / 20));  // 5 x 3
    CHECK(f[8] == Approx(12.0 / 20));  // 4 x 3
}

TEST_CASE("budget: the allocation keeps the globally largest weighted s^2, a prefix of every list") {
    // Two patches, channels Y and U, values by patch: Y {4, 3, 1} {3.5, 0.5}, U {2, 0.25} {2.5, 1.5}.
    const Material pool = hand_pool({{{4, 3, 1}, {3.5f, 0.5f}}, {{2, 0.25f}, {2.5f, 1.5f}}}, 3);
    using Counts = std::vector<std::vector<uint16_t>>;
    // Checks fit_budget against the top-T allocations in the given order (T = 0..9), whose sizes are
    // written here independently: every budget keeps the largest T whose file fits.
    auto check_order = [&](std::array<double, 3> weight, const Counts& expect_y, const Counts& expect_u) {
        engine::BudgetParams bp;
        bp.weight = weight;
        bp.write.compress = false;  // sizes then never shrink as coefficients are added
        std::vector<uint64_t> size(10);
        for (int T = 0; T <= 9; ++T) {
            Material m = pool;
            for (size_t c = 0; c < 2; ++c) {
                const auto& want = c == 0 ? expect_y[T] : expect_u[T];
                SparseChannel& ch = m.channels[c];
                std::vector<uint32_t> loc;
                std::vector<uint16_t> val;
                uint64_t at = 0;
                for (size_t p = 0; p < 2; ++p) {
                    for (uint16_t i = 0; i < want[p]; ++i) {
                        loc.push_back(ch.locations[at + i]);
                        val.push_back(ch.values[at + i]);
                    }
                    at += ch.counts[p];
                }
                ch.counts = want;
                ch.locations = loc;
                ch.values = val;
                ch.tau = *std::max_element(want.begin(), want.end());
            }
            size[T] = write_material_memory(m, bp.write).size();
        }
        for (int T = 1; T <= 9; ++T) REQUIRE(size[T] >= size[T - 1]);
        REQUIRE(size[9] > size[0]);
        for (int T = 0; T <= 9; ++T) {
            for (uint64_t extra : {uint64_t(0), uint64_t(1)}) {
                bp.budget_bytes = size[T] + extra;
                int want = 0;
                while (want < 9 && size[want + 1] <= bp.budget_bytes) ++want;
                const auto fit = engine::fit_budget(pool, {0, 1}, bp);
                INFO("T " << T << " budget " << bp.budget_bytes << " expected T " << want);
                CHECK(fit.coefficients == uint64_t(want));
                CHECK(counts_of(fit.material, 0) == expect_y[want]);
                CHECK(counts_of(fit.material, 1) == expect_u[want]);
                CHECK(fit.bytes.size() == size[want]);
                CHECK(fit.bytes.size() <= bp.budget_bytes);
                CHECK(fit.empty_bytes == size[0]);
                CHECK(fit.pool_exhausted == (want == 9));
            }
        }
        // Below the empty file: refused, naming the budget.
        bp.budget_bytes = size[0] - 1;
        CHECK_THROWS_WITH(engine::fit_budget(pool, {0, 1}, bp),
                          Catch::Contains(std::to_string(size[0] - 1)) && Catch::Contains("no coefficients"));
        CHECK(engine::empty_file_bytes(pool, bp.write) == size[0]);
    };
    // Weights Y 1, U 2: keys Y {16, 9, 1} {12.25, 0.25}, U {8, 0.125} {12.5, 4.5}; order
    // Y0 16, U1 12.5, Y1 12.25, Y0 9, U0 8, U1 4.5, Y0 1, Y1 0.25, U0 0.125.
    check_order({1, 2, 1},
                {{0, 0}, {1, 0}, {1, 0}, {1, 1}, {2, 1}, {2, 1}, {2, 1}, {3, 1}, {3, 2}, {3, 2}},
                {{0, 0}, {0, 0}, {0, 1}, {0, 1}, {0, 1}, {1, 1}, {1, 2}, {1, 2}, {1, 2}, {2, 2}});
    // Weights Y 1, U 0.1: U {0.4, 0.00625} {0.625, 0.225}; order
    // Y0 16, Y1 12.25, Y0 9, Y0 1, U1 0.625, U0 0.4, Y1 0.25, U1 0.225, U0 0.00625.
    check_order({1, 0.1, 1},
                {{0, 0}, {1, 0}, {1, 1}, {2, 1}, {3, 1}, {3, 1}, {3, 1}, {3, 2}, {3, 2}, {3, 2}},
                {{0, 0}, {0, 0}, {0, 0}, {0, 0}, {0, 0}, {0, 1}, {1, 1}, {1, 1}, {1, 2}, {2, 2}});
}

TEST_CASE("budget: a budgeted file fits, lands close, and reports the error of the decoded file") {
    Small s(400);
    const uint32_t P = s.pool.patch_count();
    REQUIRE(P == 9);
    engine::BudgetParams bp;
    bp.weight = engine::log_rgb_channel_weights(s.pre);
    const uint64_t empty = engine::empty_file_bytes(s.pool, bp.write);
    bp.budget_bytes = empty + 6000;
    const auto fit = engine::fit_budget(s.pool, {0, 1, 2}, bp);
    INFO("empty " << empty << " file " << fit.bytes.size() << " coefficients " << fit.coefficients << " of "
                  << fit.pool_coefficients << " files " << fit.files);
    CHECK(!fit.pool_exhausted);
    CHECK(fit.bytes.size() <= bp.budget_bytes);
    CHECK(double(fit.bytes.size()) >= 0.98 * double(bp.budget_bytes));
    CHECK(fit.files <= 40);
    CHECK(fit.coefficients > 6000 / 5);  // zstd makes room beyond the formula's 5 bytes a coefficient

    // The bytes are the material, counts vary per patch, and the counts follow the global threshold.
    const Material back = read_material_memory(fit.bytes.data(), fit.bytes.size());
    const auto inside = engine::inside_fraction(back);
    for (size_t c = 0; c < 3; ++c) {
        CHECK(back.channels[c].counts == fit.material.channels[c].counts);
        CHECK(back.channels[c].membership == s.pool.channels[c].membership);
        uint64_t at_pool = 0, at = 0;
        for (uint32_t p = 0; p < P; ++p) {
            const uint16_t n = back.channels[c].counts[p];
            REQUIRE(n <= s.pool.channels[c].counts[p]);
            // The first n of the pool, as a set: the layered encoding (spec 6.8) gives equal |values|
            // back by ascending location, whatever order the pool had them in.
            std::vector<uint32_t> got(back.channels[c].locations.begin() + long(at), back.channels[c].locations.begin() + long(at + n));
            std::vector<uint32_t> want(s.pool.channels[c].locations.begin() + long(at_pool),
                                       s.pool.channels[c].locations.begin() + long(at_pool + n));
            std::sort(got.begin(), got.end());
            std::sort(want.begin(), want.end());
            CHECK(got == want);
            for (uint16_t i = 0; i < n; ++i) {
                const double h = half_to_float(back.channels[c].values[at + i]);
                CHECK(float(bp.weight[c] * inside[p] * h * h) >= float(fit.threshold));
            }
            if (n < s.pool.channels[c].counts[p]) {
                const double h = half_to_float(s.pool.channels[c].values[at_pool + n]);
                CHECK(float(bp.weight[c] * inside[p] * h * h) <= float(fit.threshold));
            }
            at_pool += s.pool.channels[c].counts[p];
            at += n;
        }
    }
    std::vector<uint16_t> y = back.channels[0].counts;
    CHECK(*std::max_element(y.begin(), y.end()) > *std::min_element(y.begin(), y.end()));

    // Reported error against the format's Evaluator on every texel inside the image, every pair.
    const auto q = engine::decoded_quality([] { return engine::make_reference_kernels(); }, back, {0, 1, 2},
                                           s.reader(), 4);
    const Shape shape = back.shape();
    std::vector<float> X[3];
    for (auto& x : X) x.resize(P * shape.size());
    s.stream->read(0, P, X[0].data(), X[1].data(), X[2].data());
    const Evaluator ev(back);
    for (size_t c = 0; c < 3; ++c) {
        double err = 0, energy = 0;
        uint64_t n = 0;
        for (uint32_t y = 0; y < back.height; ++y)
            for (uint32_t x = 0; x < back.width; ++x)
                for (uint32_t v = 0; v < shape.nV; ++v)
                    for (uint32_t l = 0; l < shape.nL; ++l) {
                        const uint32_t p = x / 5 + 3 * (y / 4);
                        const double d = X[c][p * shape.size() + shape.index(x % 5, y % 4, l, v)];
                        const double r = ev.value(uint32_t(c), x, y, l, v);
                        err += (d - r) * (d - r);
                        energy += d * d;
                        ++n;
                    }
        INFO("channel " << c << " evaluator MSE " << err / n << ", reported " << q[c].mean_error);
        CHECK(n == uint64_t(14) * 11 * shape.nL * shape.nV);
        CHECK(q[c].mean_error == Approx(err / n).epsilon(1e-4));
        CHECK(q[c].mean_energy == Approx(energy / n).epsilon(1e-6));
        CHECK(q[c].mean_error < q[c].mean_energy);
    }
}

TEST_CASE("budget: a final zstd level keeps the search's threshold or more, within the budget") {
    Small s(400);
    engine::BudgetParams bp;
    bp.weight = engine::log_rgb_channel_weights(s.pre);
    bp.budget_bytes = engine::empty_file_bytes(s.pool, bp.write) + 6000;
    REQUIRE(bp.write.zstd_level == 6);
    const auto search = engine::fit_budget(s.pool, {0, 1, 2}, bp);
    CHECK(search.final_files == 0);
    CHECK(search.search_coefficients == search.coefficients);

    bp.final_zstd_level = 19;
    const auto fit = engine::fit_budget(s.pool, {0, 1, 2}, bp);
    INFO("level 6: " << search.coefficients << " coefficients, " << search.bytes.size() << " bytes; level 19: "
                     << fit.coefficients << ", " << fit.bytes.size() << " bytes, " << fit.final_files << " files");
    // The search is the same; then the level-19 files, at most max_final_files of them.
    CHECK(fit.search_coefficients == search.coefficients);
    CHECK(fit.final_files >= 1);
    CHECK(fit.final_files <= bp.max_final_files);
    CHECK(fit.files == search.files + fit.final_files);
    // Level 19 stores the same streams in fewer bytes: the threshold moves down into them.
    CHECK(fit.coefficients > search.coefficients);
    CHECK(fit.threshold <= search.threshold);
    CHECK(fit.bytes.size() <= bp.budget_bytes);
    CHECK(double(fit.bytes.size()) >= 0.98 * double(bp.budget_bytes));
    // The bytes are the material written at level 19, exactly, and read back to its streams.
    WriteOptions w19 = bp.write;
    w19.zstd_level = 19;
    CHECK(fit.bytes == write_material_memory(fit.material, w19));
    const Material back = read_material_memory(fit.bytes.data(), fit.bytes.size());
    uint64_t kept = 0;
    for (size_t c = 0; c < 3; ++c) {
        CHECK(back.channels[c].counts == fit.material.channels[c].counts);
        kept += back.channels[c].locations.size();
    }
    CHECK(kept == fit.coefficients);

    // A budget every candidate fits at level 6: level 19 keeps them all, and says so.
    bp.budget_bytes = search.bytes.size() * 100;
    const auto all = engine::fit_budget(s.pool, {0, 1, 2}, bp);
    CHECK(all.pool_exhausted);
    CHECK(all.coefficients == all.pool_coefficients);
    CHECK(all.final_files == 1);
    CHECK(all.bytes == write_material_memory(all.material, w19));
}

TEST_CASE("budget: a larger budget gives a smaller decoded error") {
    Small s(600);
    engine::BudgetParams bp;
    bp.weight = engine::log_rgb_channel_weights(s.pre);
    const uint64_t empty = engine::empty_file_bytes(s.pool, bp.write);
    double last = 1e300;
    uint64_t last_coeffs = 0;
    for (uint64_t extra : {1000, 4000, 12000}) {
        bp.budget_bytes = empty + extra;
        const auto fit = engine::fit_budget(s.pool, {0, 1, 2}, bp);
        const Material back = read_material_memory(fit.bytes.data(), fit.bytes.size());
        const auto q = engine::decoded_quality([] { return engine::make_reference_kernels(); }, back, {0, 1, 2},
                                               s.reader(), 9);
        double werr = 0;
        for (int c = 0; c < 3; ++c) werr += bp.weight[c] * q[c].mean_error;
        INFO("budget " << bp.budget_bytes << " coefficients " << fit.coefficients << " weighted error " << werr);
        CHECK(fit.coefficients > last_coeffs);
        CHECK(werr < last);
        last = werr;
        last_coeffs = fit.coefficients;
    }
}

namespace {
// 3 x 2 texels of one colour per texel column, 1 light x 2 views.
class TinySource final : public io::Source {
public:
    uint32_t width() const override { return 3; }
    uint32_t height() const override { return 2; }
    const std::vector<Direction>& lights() const override { return l_; }
    const std::vector<Direction>& views() const override { return v_; }
    std::string describe() const override { return "tiny"; }
    static std::array<float, 3> rgb(int64_t x, uint32_t v) {
        return {0.5f + 0.2f * float(x) + 0.1f * float(v), 0.25f, 0.1f + 0.3f * float(x)};
    }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override {
        (void)y0;
        for (uint32_t c = 0; c < 3; ++c)
            for (uint32_t v = 0; v < 2; ++v)
                for (uint32_t ty = 0; ty < h; ++ty)
                    for (uint32_t tx = 0; tx < w; ++tx)
                        out[((c * 2 + v) * h + ty) * w + tx] = rgb(std::min<int64_t>(x0 + tx, 2), v)[c];
    }

private:
    std::vector<Direction> l_{Direction{0, 0}}, v_{Direction{0, 0}, Direction{0.5f, 1}};
};
}  // namespace

TEST_CASE("budget: linear-RGB weights are the squared linear error of a unit normalised error") {
    TinySource src;
    Preprocess pre;
    pre.mean = {-1.0f, -0.5f};
    pre.stddev = {2.0f, 0.5f};
    // Patches of 2 x 2: patch 0 = columns 0, 1; patch 1 = column 2 (half of it inside).
    const auto w = engine::linear_rgb_patch_weights(src, pre, 2, 2);
    REQUIRE(w.size() == 2);
    // Independently: push one channel of the normalised value of each texel and pair by a small
    // step through the decoder's inverse transform and measure the linear-RGB change.
    const float step = 1e-3f;
    for (uint32_t p = 0; p < 2; ++p)
        for (int c = 0; c < 3; ++c) {
            double sum = 0;
            for (uint32_t v = 0; v < 2; ++v)
                for (int64_t x = 2 * p; x < std::min<int64_t>(2 * p + 2, 3); ++x) {
                    const auto rgb = TinySource::rgb(x, v);
                    float n[3], back[3];
                    io::forward_sample(pre, v, rgb.data(), n);
                    n[c] += step;
                    io::inverse_sample(pre, v, n, back);
                    double d2 = 0;
                    for (int k = 0; k < 3; ++k) d2 += (double(back[k]) - rgb[k]) * (double(back[k]) - rgb[k]);
                    sum += 2 * d2 / (double(step) * step);  // both rows of the patch
                }
            INFO("patch " << p << " channel " << c);
            CHECK(w[p][c] == Approx(sum / (4 * 2)).epsilon(0.01));  // mean over 2 x 2 texels x 2 pairs
        }
    // Without any pre-processing every weight is 1 per element inside the image.
    Preprocess none;
    none.log = none.yuv = none.normalize = false;
    const auto w1 = engine::linear_rgb_patch_weights(src, none, 2, 2);
    CHECK(w1[0] == std::array<double, 3>{1, 1, 1});
    CHECK(w1[1] == std::array<double, 3>{0.5, 0.5, 0.5});
}

TEST_CASE("budget: per-patch weights steer the allocation to the heavier patch") {
    // Equal lists in two patches: with patch 1 ten times heavier, it gets its coefficients first.
    const Material pool = hand_pool({{{3, 2, 1}, {3, 2, 1}}}, 3);
    engine::BudgetParams bp;
    bp.write.compress = false;
    bp.patch_weight = {{1, 1, 1}, {10, 10, 10}};
    // Keys: patch 0 {9, 4, 1}, patch 1 {90, 40, 10}: the first three kept are all of patch 1.
    Material three = pool;
    three.channels[0].counts = {0, 3};
    three.channels[0].locations = {0, 1, 2};
    three.channels[0].values = {pool.channels[0].values.begin() + 3, pool.channels[0].values.end()};
    bp.budget_bytes = write_material_memory(three, bp.write).size();
    const auto fit = engine::fit_budget(pool, {0}, bp);
    CHECK(fit.material.channels[0].counts == std::vector<uint16_t>{0, 3});
    bp.patch_weight = {{1, 1, 1}};
    CHECK_THROWS_WITH(engine::fit_budget(pool, {0}, bp), Catch::Contains("1 patch weights for 2 patches"));
}

TEST_CASE("budget: border-aware allocation keeps border atoms first and every list in magnitude order") {
    // One 4 x 4 patch, identity dictionaries: the atom of location l1 + 4 l2 (+ 16 l3) is the texel
    // (l1, l2), on the border unless both are 1 or 2. Values: 4 (texel (1, 1), inside), 3 ((0, 0),
    // border), 2.5 ((2, 1), inside), 2 ((3, 3), border).
    Material pool;
    pool.width = pool.height = 4;
    pool.m1 = pool.m2 = 4;
    pool.lights = {Direction{0, 0}, Direction{0.5f, 1}};
    pool.views = {Direction{0, 0}};
    pool.pre.normalize = false;
    pool.K = 1;
    SparseChannel ch;
    ch.name = 'Y';
    ch.tau = 4;
    ch.ensemble.K = 1;
    ch.ensemble.shape = pool.shape();
    for (int j = 0; j < 4; ++j) {
        const uint32_t n = ch.ensemble.shape.dim(j);
        ch.ensemble.mode[j].assign(size_t(n) * n, 0.0f);
        for (uint32_t i = 0; i < n; ++i) ch.ensemble.mode[j][i * n + i] = 1.0f;
    }
    ch.membership = {0};
    ch.counts = {4};
    ch.locations = {1 + 4 * 1, 0, 2 + 4 * 1, 3 + 4 * 3};
    for (float v : {4.0f, 3.0f, 2.5f, 2.0f}) ch.values.push_back(float_to_half(v));
    pool.channels = {ch};

    engine::BudgetParams bp;
    bp.write.compress = false;
    // Sizes of the files with 0..4 coefficients (the size depends on the count only).
    std::vector<uint64_t> size;
    for (uint16_t n = 0; n <= 4; ++n) {
        Material m = pool;
        m.channels[0].counts = {n};
        m.channels[0].locations.resize(n);
        m.channels[0].values.resize(n);
        m.channels[0].tau = std::max<uint16_t>(n, 1);
        size.push_back(write_material_memory(m, bp.write).size());
    }
    auto kept = [&](double border, uint16_t n) {
        bp.border = border;
        bp.budget_bytes = size[n];
        const auto fit = engine::fit_budget(pool, {0}, bp);
        REQUIRE(fit.material.channels[0].counts == std::vector<uint16_t>{n});
        std::vector<float> v;
        for (uint16_t h : fit.material.channels[0].values) v.push_back(half_to_float(h));
        CHECK(std::is_sorted(v.rbegin(), v.rend()));  // non-increasing
        return fit.material.channels[0].locations;
    };
    // Off: prefixes of the magnitude order.
    CHECK(kept(0, 1) == std::vector<uint32_t>{5});
    CHECK(kept(0, 2) == std::vector<uint32_t>{5, 0});
    // Border 1: keys 16, 9 x 2 = 18, 6.25, 4 x 2 = 8: the border texel (0, 0) first, then (1, 1),
    // then (3, 3) before (2, 1); the file lists them by magnitude.
    CHECK(kept(1, 1) == std::vector<uint32_t>{0});
    CHECK(kept(1, 2) == std::vector<uint32_t>{5, 0});
    CHECK(kept(1, 3) == std::vector<uint32_t>{5, 0, 15});
    CHECK(kept(1, 4) == std::vector<uint32_t>{5, 0, 6, 15});
    bp.border = -1;
    bp.budget_bytes = size[4];
    CHECK_THROWS_WITH(engine::fit_budget(pool, {0}, bp), Catch::Contains("border"));
}
