// The CPU evaluator against an independent dense reconstruction S x1 U1 x2 U2 x3 U3 x4 U4, and for
// the joint angular kind (spec 6.9) against the direct sum s U1 U2 J.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <random>

#include "btfz/btfz.h"
#include "btfz/colour.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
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

// ---- The evaluator's term loops (8 lanes, AVX2 where the CPU has it) against the plain sums ----

namespace {
// The plain sum of spec 8.1 / 6.9 as the evaluator formed it before its 8-lane loops: products left
// to right (s U1 U2 U3 U4, joint s U1 U2 J) in float, added in coefficient order; `abs` the sum of
// the products' magnitudes (the scale of a reordered sum's rounding).
float plain_sum(const Material& m, size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v, double& abs) {
    const SparseChannel& ch = m.channels[c];
    const Ensemble& e = ch.ensemble;
    const uint32_t m1 = m.m1, m2 = m.m2, nL = uint32_t(m.lights.size()), nV = uint32_t(m.views.size());
    const uint32_t p = x / m1 + m.patches_x() * (y / m2), i1 = x % m1, i2 = y % m2, k = ch.membership[p];
    uint64_t q0 = 0;
    for (uint32_t q = 0; q < p; ++q) q0 += ch.counts[q];
    float sum = 0;
    abs = 0;
    for (uint64_t q = q0; q < q0 + ch.counts[p]; ++q) {
        uint32_t idx = ch.locations[size_t(q)];
        const uint32_t l1 = idx % m1; idx /= m1;
        const uint32_t l2 = idx % m2; idx /= m2;
        const float u1 = e.mode[0][size_t(k) * m1 * m1 + l1 * m1 + i1], u2 = e.mode[1][size_t(k) * m2 * m2 + l2 * m2 + i2];
        float t = half_to_float(ch.values[size_t(q)]) * u1 * u2;
        if (e.joint()) {
            const uint64_t A = uint64_t(nL) * nV, r = e.joint_rank;
            t = t * e.mode[2][size_t((k * r + idx) * A + l + nL * v)];
        } else {
            const uint32_t l3 = idx % nL, l4 = idx / nL;
            t = t * e.mode[2][size_t(k) * nL * nL + l3 * nL + l] * e.mode[3][size_t(k) * nV * nV + l4 * nV + v];
        }
        sum += t;
        abs += std::fabs(double(t));
    }
    return sum;
}

// Random materials of both kinds whose patches hold 0 to tau coefficients (below, at and across
// multiples of 8: the lanes' remainder).
Material loop_material(int trial, bool joint, uint32_t m1 = 0) {
    std::mt19937_64 pick(5000 + trial);
    test::Params p;
    p.width = 4 + uint32_t(pick() % 20);
    p.height = 3 + uint32_t(pick() % 12);
    p.m1 = m1 ? m1 : 1 + uint32_t(pick() % 6);
    p.m2 = 1 + uint32_t(pick() % 6);
    if (m1) p.width = 2 * m1 + 3;
    p.nL = 1 + uint32_t(pick() % 9);
    p.nV = 1 + uint32_t(pick() % 7);
    p.K = 1 + uint32_t(pick() % 3);
    p.tau = 1 + uint32_t(pick() % 70);
    p.full = trial % 3 == 0;
    p.tau = std::min<uint32_t>(p.tau, p.m1 * p.m2 * p.nL * p.nV);
    Material m = test::random_material(p, 6000 + trial);
    if (joint) test::make_joint(m, 1 + uint32_t(pick() % (p.nL * p.nV)), 7000 + trial);
    return m;
}

// An evaluator whose loops are capped at `level` (0 scalar, 1 AVX2 gathers; BTFZ_EVAL_SIMD is read
// at construction). Without the instructions the evaluator runs the lower level anyway.
std::unique_ptr<Evaluator> capped_evaluator(const Material& m, const char* level) {
    setenv("BTFZ_EVAL_SIMD", level, 1);
    auto e = std::make_unique<Evaluator>(m);
    unsetenv("BTFZ_EVAL_SIMD");
    return e;
}
}  // namespace

TEST_CASE("term loops: values within one rounding per term of the plain sums, both kinds, sampled and Eq. 1") {
    for (int trial = 0; trial < 16; ++trial) {
        const bool joint = trial % 2 == 1;
        const Material m = loop_material(trial, joint);
        const Evaluator ev(m);
        INFO("trial " << trial << (joint ? " joint" : " separable") << " m1 " << m.m1 << " m2 " << m.m2 << " nL "
                      << m.lights.size() << " nV " << m.views.size());
        const uint32_t nL = uint32_t(m.lights.size()), nV = uint32_t(m.views.size());
        size_t exact = 0, checked = 0;
        for (size_t c = 0; c < m.channels.size(); ++c)
            for (uint32_t y = 0; y < m.height; ++y)
                for (uint32_t x = 0; x < m.width; ++x) {
                    const uint32_t l = (x + 3 * y + uint32_t(c)) % nL, v = (2 * x + y) % nV;
                    double abs = 0;
                    const float want = plain_sum(m, c, x, y, l, v, abs);
                    const float got = ev.value(c, x, y, l, v);
                    const uint32_t p = ev.patch_of(x, y), n = m.channels[c].counts[p];
                    // Two orders of the same n float additions differ by at most 2 (n - 1) 2^-24 sum |t|.
                    REQUIRE(std::fabs(double(got) - want) <= double(n) * std::ldexp(abs, -23) + 1e-30);
                    exact += got == want;
                    ++checked;
                }
        CHECK(exact > 0);
        // rgb and Eq. 1 against the plain sums through the same denormalisation and colour transform.
        std::mt19937 dr(300 + trial);
        std::uniform_real_distribution<float> th(0.f, 1.5f), ph(-3.1f, 3.1f);
        for (int q = 0; q < 30 && ev.has_rgb(); ++q) {
            const uint32_t x = dr() % m.width, y = dr() % m.height, l = dr() % nL, v = dr() % nV;
            float lc[3], want[3], got[3];
            double abs;
            for (int k = 0; k < 3; ++k) lc[k] = denormalize(m.pre, l + nL * v, plain_sum(m, size_t(k), x, y, l, v, abs));
            log_channels_to_rgb(m.pre, lc, want);
            ev.rgb(x, y, l, v, got);
            for (int k = 0; k < 3; ++k) REQUIRE(got[k] == Approx(want[k]).epsilon(1e-5).margin(1e-6));
            const Direction ld{th(dr), ph(dr)}, vd{th(dr), ph(dr)};
            const AngularPair pl = nearest_two(m.lights, ld), pv = nearest_two(m.views, vd);
            for (int k = 0; k < 3; ++k) {
                float s = 0;
                for (int a = 0; a < 2; ++a)
                    for (int b = 0; b < 2; ++b) {
                        const float w = pl.weight[a] * pv.weight[b];
                        if (w != 0.f)
                            s += w * denormalize(m.pre, pl.index[a] + nL * pv.index[b], plain_sum(m, size_t(k), x, y, pl.index[a], pv.index[b], abs));
                    }
                lc[k] = s;
            }
            log_channels_to_rgb(m.pre, lc, want);
            ev.rgb_at(x, y, ld, vd, got);
            for (int k = 0; k < 3; ++k) REQUIRE(got[k] == Approx(want[k]).epsilon(1e-5).margin(1e-6));
        }
    }
}

TEST_CASE("term loops: the 8-wide (AVX-512 permutes, AVX2 gathers), scalar, decoded-term and location paths give the same floats") {
    for (int trial = 0; trial < 14; ++trial) {
        const bool joint = trial % 2 == 0;
        // The last two: m1 > 16, rows wider than the permutes' 16 entries (the gathers then).
        const Material m = loop_material(100 + trial, joint, trial >= 12 ? 17 + trial % 3 : 0);
        INFO("trial " << trial << (joint ? " joint" : " separable"));
        std::vector<std::vector<uint64_t>> first(m.channels.size());
        std::vector<std::vector<Term>> terms(m.channels.size());
        for (size_t c = 0; c < m.channels.size(); ++c) {
            first[c].assign(1, 0);
            for (uint16_t n : m.channels[c].counts) first[c].push_back(first[c].back() + n);
            const SparseChannel& ch = m.channels[c];
            terms[c].resize(ch.locations.size());
            decode_terms(m.shape(), ch.locations.data(), ch.values.data(), terms[c].size(), terms[c].data(), ch.ensemble.joint_rank);
        }
        auto lookup = [&](bool with_terms) {
            return [&, with_terms](size_t c, uint32_t patch, PatchView& pv) {
                const SparseChannel& ch = m.channels[c];
                pv.k = ch.membership[patch];
                pv.count = uint32_t(first[c][patch + 1] - first[c][patch]);
                pv.locations = ch.locations.data() + first[c][patch];
                pv.values = ch.values.data() + first[c][patch];
                pv.terms = with_terms ? terms[c].data() + first[c][patch] : nullptr;
                return true;
            };
        };
        const Evaluator wide(m), with_terms(m, lookup(true)), with_locations(m, lookup(false));
        const auto scalar = capped_evaluator(m, "0"), gathers = capped_evaluator(m, "1");
        const Evaluator* all[] = {scalar.get(), gathers.get(), &with_terms, &with_locations};
        std::mt19937 dr(400 + trial);
        std::uniform_real_distribution<float> th(0.f, 1.5f), ph(-3.1f, 3.1f);
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x) {
                const uint32_t l = dr() % m.lights.size(), v = dr() % m.views.size();
                const Direction ld{th(dr), ph(dr)}, vd{th(dr), ph(dr)};
                for (const Evaluator* e : all) {
                    for (size_t c = 0; c < m.channels.size(); ++c) {
                        REQUIRE(e->value(c, x, y, l, v) == wide.value(c, x, y, l, v));
                        REQUIRE(e->log_value_at(c, x, y, ld, vd) == wide.log_value_at(c, x, y, ld, vd));
                    }
                    float a[3], b[3];
                    e->rgb(x, y, l, v, a);
                    wide.rgb(x, y, l, v, b);
                    for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
                    e->rgb_at(x, y, ld, vd, a);
                    wide.rgb_at(x, y, ld, vd, b);
                    for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
                }
                // Eq. 1 at a sampled pair is that pair's value bit for bit (the four-tap sums are
                // formed as the one-tap sum).
                for (size_t c = 0; c < m.channels.size(); ++c)
                    REQUIRE(wide.log_value_at(c, x, y, m.lights[l], m.views[v]) ==
                            denormalize(m.pre, l + uint32_t(m.lights.size()) * v, wide.value(c, x, y, l, v)));
            }
    }
}

TEST_CASE("Eq. 1: the remembered nearest pairs belong to their evaluator (two direction tables, one thread)") {
    test::Params p;
    p.nL = 7; p.nV = 5; p.tau = 20;
    Material a = test::random_material(p, 51);
    Material b = a;
    for (Direction& d : b.lights) d.phi = -d.phi + 0.3f;  // another light table
    for (Direction& d : b.views) d.theta *= 0.5f;
    const Evaluator ea(a), eb(b);
    const Direction ld{0.6f, 0.9f}, vd{0.4f, -1.2f};
    for (int rep = 0; rep < 3; ++rep)
        for (const Material* m : {&a, &b}) {
            const Evaluator& e = m == &a ? ea : eb;
            const AngularPair pl = nearest_two(m->lights, ld), pv = nearest_two(m->views, vd);
            float X[2][2], want = 0;
            for (int i = 0; i < 2; ++i)
                for (int j = 0; j < 2; ++j) X[i][j] = e.value(0, 5, 4, pl.index[i], pv.index[j]);
            for (int i = 0; i < 2; ++i)
                for (int j = 0; j < 2; ++j) {
                    const float w = pl.weight[i] * pv.weight[j];
                    if (w != 0.f) want += w * denormalize(m->pre, pl.index[i] + p.nL * pv.index[j], X[i][j]);
                }
            REQUIRE(e.log_value_at(0, 5, 4, ld, vd) == want);
        }
}

TEST_CASE("C API batch calls give the single calls' floats (both kinds, sampled and Eq. 1, 1 and 2 threads)") {
    for (int kind = 0; kind < 2; ++kind) {
        test::Params p;
        p.width = 30; p.height = 21; p.m1 = 5; p.m2 = 3; p.nL = 6; p.nV = 5; p.tau = 37;
        Material m = test::random_material(p, 61 + kind);
        if (kind) test::make_joint(m, 11, 63);
        const std::vector<uint8_t> bytes = write_material_memory(m);
        btfz_file* f = nullptr;
        REQUIRE(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &f) == BTFZ_OK);
        std::mt19937 rng(71);
        std::uniform_real_distribution<float> th(0.f, 1.4f), ph(-3.1f, 3.1f);
        std::vector<btfz_sample_query> sq(300);
        std::vector<btfz_direction_query> dq(300);
        for (size_t i = 0; i < sq.size(); ++i) {
            sq[i] = btfz_sample_query{uint32_t(rng() % p.width), uint32_t(rng() % p.height), uint32_t(rng() % p.nL), uint32_t(rng() % p.nV)};
            // Runs of equal directions (as a frame) and changes between them.
            if (i % 7) dq[i] = dq[i - 1], dq[i].x = sq[i].x, dq[i].y = sq[i].y;
            else dq[i] = btfz_direction_query{sq[i].x, sq[i].y, th(rng), ph(rng), th(rng), ph(rng)};
        }
        for (uint32_t threads : {1u, 2u}) {
            std::vector<float> bs(3 * sq.size()), bd(3 * dq.size());
            REQUIRE(btfz_eval_sampled_batch(f, sq.data(), sq.size(), bs.data(), threads) == BTFZ_OK);
            REQUIRE(btfz_eval_direction_batch(f, dq.data(), dq.size(), bd.data(), threads) == BTFZ_OK);
            for (size_t i = 0; i < sq.size(); ++i) {
                float a[3], b[3];
                REQUIRE(btfz_eval_sampled(f, sq[i].x, sq[i].y, sq[i].light, sq[i].view, a) == BTFZ_OK);
                REQUIRE(btfz_eval_direction(f, dq[i].x, dq[i].y, dq[i].light_theta, dq[i].light_phi, dq[i].view_theta,
                                            dq[i].view_phi, b) == BTFZ_OK);
                for (int k = 0; k < 3; ++k) {
                    REQUIRE(bs[3 * i + k] == a[k]);
                    REQUIRE(bd[3 * i + k] == b[k]);
                }
            }
        }
        btfz_close(f);
    }
}
