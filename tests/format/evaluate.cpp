// The CPU evaluator against an independent dense reconstruction S x1 U1 x2 U2 x3 U3 x4 U4.
#include <catch2/catch.hpp>

#include "btfz/colour.hpp"
#include "btfz/evaluate.hpp"
#include "support.hpp"

using namespace btfz;

namespace {
// Dense patch reconstruction by four successive mode products (SparseBTF supplement, spec section 8.1).
std::vector<double> dense_patch(const Material& m, size_t c, uint32_t p) {
    const SparseChannel& ch = m.channels[c];
    const Shape s = m.shape();
    const uint32_t n[4] = {s.m1, s.m2, s.nL, s.nV};
    uint64_t first = 0;
    for (uint32_t q = 0; q < p; ++q) first += ch.counts[q];
    std::vector<double> t(size_t(s.size()), 0.0);
    for (uint32_t i = 0; i < ch.counts[p]; ++i) t[ch.locations[size_t(first + i)]] = half_to_float(ch.values[size_t(first + i)]);
    const uint32_t k = ch.membership[p];
    for (int j = 0; j < 4; ++j) {
        std::vector<double> o(t.size(), 0.0);
        uint64_t stride = 1;
        for (int q = 0; q < j; ++q) stride *= n[q];
        for (uint64_t idx = 0; idx < t.size(); ++idx) {
            if (t[idx] == 0.0) continue;
            const uint32_t a = uint32_t((idx / stride) % n[j]);
            const uint64_t base = idx - uint64_t(a) * stride;
            for (uint32_t r = 0; r < n[j]; ++r) o[base + r * stride] += ch.ensemble.at(j, k, r, a) * t[idx];
        }
        t.swap(o);
    }
    return t;
}
}  // namespace

TEST_CASE("evaluator value equals the dense mode-product reconstruction") {
    test::Params p;
    p.width = 10; p.height = 7; p.m1 = 4; p.m2 = 3; p.nL = 4; p.nV = 3; p.K = 2; p.tau = 15;
    const Material m = test::random_material(p, 11);
    const Evaluator ev(m);
    const Shape s = m.shape();
    for (size_t c = 0; c < m.channels.size(); ++c)
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x) {
                const uint32_t patch = x / m.m1 + m.patches_x() * (y / m.m2);
                const std::vector<double> d = dense_patch(m, c, patch);
                for (uint32_t v = 0; v < s.nV; ++v)
                    for (uint32_t l = 0; l < s.nL; ++l)
                        REQUIRE(ev.value(c, x, y, l, v) == Approx(d[s.index(x % m.m1, y % m.m2, l, v)]).margin(1e-4));
            }
}

TEST_CASE("evaluator rgb undoes normalisation, YUV and log in that order") {
    const Material m = test::random_material({}, 12);
    const Evaluator ev(m);
    REQUIRE(ev.has_rgb());
    const uint32_t x = 21, y = 16, l = 3, v = 2, j = l + 5 * v;  // nL = 5
    float rgb[3];
    ev.rgb(x, y, l, v, rgb);
    float c[3];
    rgb_to_log_channels(m.pre, rgb, c);
    for (int k = 0; k < 3; ++k) REQUIRE(c[k] == Approx(m.pre.mean[j] + m.pre.stddev[j] * ev.value(size_t(k), x, y, l, v)).margin(2e-3));
}

TEST_CASE("angular interpolation: exact at samples, angle-weighted between the nearest two") {
    Material m = test::random_material({}, 13);
    const Evaluator ev(m);
    float a[3], b[3];
    ev.rgb(5, 6, 2, 1, a);
    ev.rgb_at(5, 6, m.lights[2], m.views[1], b);
    for (int k = 0; k < 3; ++k) REQUIRE(b[k] == Approx(a[k]).epsilon(1e-5));

    // Two lights on the meridian phi = 0 at theta 0 and 0.4, one view: theta 0.1 is 0.1 rad from the
    // first and 0.3 from the second, so the weights are 0.3/0.4 and 0.1/0.4.
    test::Params p;
    p.nL = 2; p.nV = 1;
    Material two = test::random_material(p, 14);
    two.lights = {{0.f, 0.f}, {0.4f, 0.f}};
    two.views = {{0.2f, 1.f}};
    const Evaluator e2(two);
    const float lv0 = two.pre.mean[0] + two.pre.stddev[0] * e2.value(0, 3, 4, 0, 0);
    const float lv1 = two.pre.mean[1] + two.pre.stddev[1] * e2.value(0, 3, 4, 1, 0);
    REQUIRE(e2.log_value_at(0, 3, 4, {0.1f, 0.f}, {0.2f, 1.f}) == Approx(0.75f * lv0 + 0.25f * lv1).margin(1e-4));
}
