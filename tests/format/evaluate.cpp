// The CPU evaluator against an independent dense reconstruction S x1 U1 x2 U2 x3 U3 x4 U4, and for
// the joint angular kind (spec 6.9) against the direct sum s U1 U2 J.
#include <catch2/catch.hpp>

#include "btfz/colour.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/interp.hpp"
#include "joint_decode_support.hpp"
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

// ---- The joint angular kind (spec 6.9) ----


TEST_CASE("joint evaluator equals the direct sum of spec 6.9, sampled and interpolated, on random joint materials") {
    std::mt19937_64 pick(901);
    for (int trial = 0; trial < 12; ++trial) {
        test::Params p;
        p.width = 3 + uint32_t(pick() % 20);
        p.height = 3 + uint32_t(pick() % 15);
        p.m1 = 1 + uint32_t(pick() % 5);
        p.m2 = 1 + uint32_t(pick() % 5);
        p.nL = 1 + uint32_t(pick() % 7);
        p.nV = 1 + uint32_t(pick() % 6);
        p.K = 1 + uint32_t(pick() % 3);
        p.tau = 1 + uint32_t(pick() % 30);
        const char* const sets[] = {"Y", "YU", "YUV", "V", "UV"};
        p.channels = sets[trial % 5];
        Material m = test::random_material(p, 1000 + trial);
        const uint32_t A = p.nL * p.nV, r = 1 + uint32_t(pick() % A);  // 1 <= r <= nL nV
        test::make_joint(m, r, 2000 + trial);
        INFO("trial " << trial << ": " << p.m1 << "x" << p.m2 << " nL " << p.nL << " nV " << p.nV << " r " << r << " K "
                      << p.K << " channels " << p.channels);
        const Evaluator ev(m);
        for (size_t c = 0; c < m.channels.size(); ++c) {
            REQUIRE(m.channels[c].ensemble.joint());
            for (uint32_t y = 0; y < m.height; y += 2)
                for (uint32_t x = 0; x < m.width; ++x)
                    for (uint32_t v = 0; v < p.nV; ++v)
                        for (uint32_t l = 0; l < p.nL; ++l)
                            REQUIRE(ev.value(c, x, y, l, v) ==
                                    Approx(test::joint_direct_sum(m, c, x, y, l, v)).epsilon(1e-5).margin(1e-5));
        }
        // Eq. 1 (spec 8.3) on the denormalised values at the four nearest pairs.
        std::mt19937 dr(77 + trial);
        std::uniform_real_distribution<float> th(0.f, 1.5f), ph(-3.1f, 3.1f);
        for (int q = 0; q < 40; ++q) {
            const uint32_t x = dr() % m.width, y = dr() % m.height;
            const Direction ld{th(dr), ph(dr)}, vd{th(dr), ph(dr)};
            const AngularPair pl = nearest_two(m.lights, ld), pv = nearest_two(m.views, vd);
            for (size_t c = 0; c < m.channels.size(); ++c) {
                double want = 0;
                for (int a = 0; a < 2; ++a)
                    for (int b = 0; b < 2; ++b) {
                        const uint32_t j = pl.index[a] + p.nL * pv.index[b];
                        const double X = test::joint_direct_sum(m, c, x, y, pl.index[a], pv.index[b]);
                        want += double(pl.weight[a]) * pv.weight[b] * (m.pre.mean[j] + m.pre.stddev[j] * X);
                    }
                REQUIRE(ev.log_value_at(c, x, y, ld, vd) == Approx(want).epsilon(1e-5).margin(1e-4));
            }
            if (ev.has_rgb()) {
                float a[3], b[3], lc[3];
                ev.rgb_at(x, y, ld, vd, a);
                for (int k = 0; k < 3; ++k) lc[k] = ev.log_value_at(size_t(k), x, y, ld, vd);
                log_channels_to_rgb(m.pre, lc, b);
                for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
            }
        }
    }
}

TEST_CASE("joint evaluator: the full-rank Kronecker basis J = U3 (x) U4 gives the separable values") {
    // J(k)[l + nL v, l3 + nL l4] = U3(k)[l, l3] U4(k)[v, l4] with r = nL nV, and the same locations
    // (l1 + m1 (l2 + m2 (l3 + nL l4)) reads as l1 + m1 (l2 + m2 a) with a = l3 + nL l4).
    test::Params p;
    p.nL = 4; p.nV = 3; p.tau = 20;
    const Material sep = test::random_material(p, 41);
    Material joint = sep;
    const uint32_t nL = p.nL, nV = p.nV, A = nL * nV;
    for (SparseChannel& ch : joint.channels) {
        Ensemble& e = ch.ensemble;
        std::vector<float> J(size_t(e.K) * A * A);
        for (uint32_t k = 0; k < e.K; ++k)
            for (uint32_t a = 0; a < A; ++a)
                for (uint32_t j = 0; j < A; ++j)
                    J[(size_t(k) * A + a) * A + j] = e.at(2, k, j % nL, a % nL) * e.at(3, k, j / nL, a / nL);
        e.joint_rank = A;
        e.mode[2] = J;
        e.mode[3].clear();
    }
    const Evaluator es(sep), ej(joint);
    for (size_t c = 0; c < 3; ++c)
        for (uint32_t y = 0; y < sep.height; y += 3)
            for (uint32_t x = 0; x < sep.width; ++x)
                for (uint32_t v = 0; v < nV; ++v)
                    for (uint32_t l = 0; l < nL; ++l)
                        REQUIRE(ej.value(c, x, y, l, v) == Approx(es.value(c, x, y, l, v)).epsilon(1e-5).margin(1e-6));
    float a[3], b[3];
    es.rgb_at(7, 9, {0.5f, 1.f}, {0.3f, -2.f}, a);
    ej.rgb_at(7, 9, {0.5f, 1.f}, {0.3f, -2.f}, b);
    for (int k = 0; k < 3; ++k) REQUIRE(b[k] == Approx(a[k]).epsilon(1e-5));
}

TEST_CASE("joint evaluator: per-patch lookups without terms (streaming path) give the same floats as the terms path") {
    test::Params p;
    p.nL = 6; p.nV = 5; p.m1 = 5; p.m2 = 3; p.tau = 40;
    Material m = test::random_material(p, 42);
    test::make_joint(m, 17, 43);
    std::vector<std::vector<uint64_t>> first(m.channels.size());
    for (size_t c = 0; c < m.channels.size(); ++c) {
        first[c].assign(1, 0);
        for (uint16_t n : m.channels[c].counts) first[c].push_back(first[c].back() + n);
    }
    const Evaluator whole(m);
    const Evaluator plain(m, [&](size_t c, uint32_t patch, PatchView& pv) {
        const SparseChannel& ch = m.channels[c];
        pv.k = ch.membership[patch];
        pv.count = uint32_t(first[c][patch + 1] - first[c][patch]);
        pv.locations = ch.locations.data() + first[c][patch];
        pv.values = ch.values.data() + first[c][patch];
        pv.terms = nullptr;  // the location decode of every evaluation
        return true;
    });
    for (uint32_t y = 0; y < m.height; ++y)
        for (uint32_t x = 0; x < m.width; ++x) {
            const uint32_t l = (x + y) % p.nL, v = (3 * x + y) % p.nV;
            for (size_t c = 0; c < 3; ++c) REQUIRE(plain.value(c, x, y, l, v) == whole.value(c, x, y, l, v));
            float a[3], b[3];
            whole.rgb_at(x, y, {0.1f * float(x % 10), 0.3f * float(y)}, {0.7f, -0.2f * float(x)}, a);
            plain.rgb_at(x, y, {0.1f * float(x % 10), 0.3f * float(y)}, {0.7f, -0.2f * float(x)}, b);
            for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
            // Eq. 1 at a sampled pair is that pair's value, bit for bit (values4 forms value()'s sums).
            whole.rgb(x, y, l, v, a);
            whole.rgb_at(x, y, m.lights[l], m.views[v], b);
            for (int k = 0; k < 3; ++k) REQUIRE(b[k] == Approx(a[k]).epsilon(1e-6));
        }
}
