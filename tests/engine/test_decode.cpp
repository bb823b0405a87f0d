// GPU decoding (btfz_decode.glsl) against the CPU evaluator of format/ on random materials.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <random>

#include "btfz/engine/border_refit.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "engine_fixture.hpp"
#include "material_fixture.hpp"

using namespace btfz;

TEST_CASE("GPU decode equals the CPU evaluator: sampled values, sampled RGB, Eq. 1 RGB") {
    std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    INFO("seed " << seed);
    struct Case { uint32_t w, h, m1, m2, nL, nV, K, tau; };
    const Case cases[] = {{13, 7, 4, 3, 5, 6, 3, 20}, {20, 20, 10, 10, 9, 7, 2, 40}, {5, 9, 2, 5, 1, 3, 1, 8}};
    uint32_t i = 0;
    for (const Case& c : cases) {
        const Material m = test::random_material(c.w, c.h, c.m1, c.m2, c.nL, c.nV, c.K, c.tau, seed + i++);
        const Evaluator ev(m);
        engine::GpuDecoder dec(test::context(), m);
        engine::Rng rng(seed ^ i);
        const auto q = test::random_queries(rng, 150, c.w, c.h, c.nL, c.nV, true);
        const auto vals = dec.values(q);
        const auto rgbs = dec.rgb_sampled(q);
        const auto rgbd = dec.rgb(q);
        for (size_t n = 0; n < q.size(); ++n) {
            const auto& t = q[n];
            for (size_t ch = 0; ch < 3; ++ch) {
                const float r = ev.value(ch, t.x, t.y, t.light, t.view);
                CHECK(vals[3 * n + ch] == Approx(r).epsilon(1e-4).margin(1e-4));
            }
            float a[3], b[3];
            ev.rgb(t.x, t.y, t.light, t.view, a);
            ev.rgb_at(t.x, t.y, t.light_dir, t.view_dir, b);
            for (int ch = 0; ch < 3; ++ch) {
                CHECK(rgbs[3 * n + ch] == Approx(a[ch]).epsilon(1e-4).margin(1e-6));
                CHECK(rgbd[3 * n + ch] == Approx(b[ch]).epsilon(1e-3).margin(1e-6));
            }
        }
    }
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("Eq. 1 at a sampled direction equals the sampled value") {
    const Material m = test::random_material(10, 10, 5, 5, 6, 6, 2, 30, 42);
    engine::GpuDecoder dec(test::context(), m);
    std::vector<engine::TexelQuery> q;
    for (uint32_t l = 0; l < 6; ++l) {
        engine::TexelQuery t;
        t.x = 3 + l;
        t.y = 7;
        t.light = l;
        t.view = 5 - l;
        t.light_dir = m.lights[l];
        t.view_dir = m.views[5 - l];
        q.push_back(t);
    }
    const auto a = dec.rgb_sampled(q), b = dec.rgb(q);
    for (size_t i = 0; i < a.size(); ++i) CHECK(b[i] == Approx(a[i]).epsilon(1e-4));
}

TEST_CASE("GPU decode of patches with more coefficients than one lavapipe invocation may loop over") {
    // Three channels of up to 30000 coefficients each: together beyond lavapipe's 65535 loop
    // iterations per invocation, which the one-channel-per-invocation decoder must handle.
    const Material m = test::random_material(10, 10, 10, 10, 20, 20, 1, 30000, 5);
    const Evaluator ev(m);
    engine::GpuDecoder dec(test::context(), m);
    std::vector<engine::TexelQuery> q(4);
    for (uint32_t i = 0; i < 4; ++i) {
        q[i].x = 2 * i + 1;
        q[i].y = 9 - 2 * i;
        q[i].light = 3 * i;
        q[i].view = 19 - i;
    }
    const auto v = dec.values(q);
    const auto rgb = dec.rgb_sampled(q);
    for (uint32_t i = 0; i < 4; ++i) {
        for (size_t c = 0; c < 3; ++c)
            CHECK(v[3 * i + c] == Approx(ev.value(c, q[i].x, q[i].y, q[i].light, q[i].view)).epsilon(1e-3).margin(1e-3));
        float r[3];
        ev.rgb(q[i].x, q[i].y, q[i].light, q[i].view, r);
        for (int c = 0; c < 3; ++c) CHECK(rgb[3 * i + c] == Approx(r[c]).epsilon(1e-3).margin(1e-6));
    }
}

// The joint angular kind (spec 6.9): btfz_decode.glsl reads J(k)[l + nL v, l3] from the DICJ block.
#include "format/joint_decode_support.hpp"

TEST_CASE("GPU decode of joint angular materials equals the CPU evaluator: sampled values, sampled RGB, Eq. 1 RGB") {
    std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    INFO("seed " << seed);
    struct Case { uint32_t w, h, m1, m2, nL, nV, K, tau, r; const char* names; };
    const Case cases[] = {{13, 7, 4, 3, 5, 6, 3, 20, 11, "YUV"}, {20, 20, 10, 10, 9, 7, 2, 40, 63, "YUV"},
                          {5, 9, 2, 5, 1, 3, 1, 8, 2, "YV"}, {12, 8, 4, 4, 6, 6, 2, 60, 36, "Y"}};
    uint32_t i = 0;
    double worst[3] = {0, 0, 0};  // largest relative difference: values, sampled RGB, Eq. 1 RGB
    double largest = 0;           // largest |CPU value|: the comparison is not of zeros
    for (const Case& c : cases) {
        Material m = test::random_material(c.w, c.h, c.m1, c.m2, c.nL, c.nV, c.K, c.tau, seed + i++, c.names);
        test::make_joint(m, c.r, seed + 100 + i);
        const Evaluator ev(m);
        engine::GpuDecoder dec(test::context(), m);
        engine::Rng rng(seed ^ (i * 7919));
        const auto q = test::random_queries(rng, 200, c.w, c.h, c.nL, c.nV, true);
        const auto vals = dec.values(q);
        const auto rgbs = dec.rgb_sampled(q);
        const auto rgbd = dec.rgb(q);
        auto rel = [](double got, double want) { return std::fabs(got - want) / std::max(1e-3, std::fabs(want)); };
        const char* slots = m.pre.yuv ? "YUV" : "RGB";
        for (size_t n = 0; n < q.size(); ++n) {
            const auto& t = q[n];
            for (size_t s = 0; s < 3; ++s) {
                size_t ch = m.channels.size();
                for (size_t k = 0; k < m.channels.size(); ++k)
                    if (m.channels[k].name == slots[s]) ch = k;
                const float r = ch < m.channels.size() ? ev.value(ch, t.x, t.y, t.light, t.view) : 0.f;
                CHECK(vals[3 * n + s] == Approx(r).epsilon(1e-4).margin(1e-4));
                worst[0] = std::max(worst[0], rel(vals[3 * n + s], r));
                largest = std::max(largest, std::fabs(double(r)));
            }
            float a[3], b[3];
            ev.rgb(t.x, t.y, t.light, t.view, a);
            ev.rgb_at(t.x, t.y, t.light_dir, t.view_dir, b);
            for (int ch = 0; ch < 3; ++ch) {
                CHECK(rgbs[3 * n + ch] == Approx(a[ch]).epsilon(1e-4).margin(1e-6));
                CHECK(rgbd[3 * n + ch] == Approx(b[ch]).epsilon(1e-3).margin(1e-6));
                worst[1] = std::max(worst[1], rel(rgbs[3 * n + ch], a[ch]));
                worst[2] = std::max(worst[2], rel(rgbd[3 * n + ch], b[ch]));
            }
        }
    }
    WARN("joint GPU vs CPU, largest relative difference (|d| / max(1e-3, |cpu|)): values " << worst[0] << ", sampled RGB "
                                                                                       << worst[1] << ", Eq. 1 RGB " << worst[2]
                                                                                       << " (largest |value| " << largest << ")");
    CHECK(largest > 1.0);
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("GPU decode: a joint slot beside separable slots decodes each by its own kind") {
    // Kinds per channel (spec 6.9): a joint Y next to separable U and V, written to a 1.2 file and
    // read back; the word layout carries the rank per slot, and each slot decodes by its own kind.
    Material built = test::random_material(10, 10, 5, 5, 4, 3, 2, 30, 77);
    Material j = built;
    test::make_joint(j, 5, 78);
    built.channels[0] = j.channels[0];
    const std::vector<uint8_t> bytes = write_material_memory(built);
    const Material m = read_material_memory(bytes.data(), bytes.size());
    REQUIRE(m.channels[0].ensemble.joint_rank == 5);
    REQUIRE(m.channels[1].ensemble.joint_rank == 0);
    const Evaluator ev(m);
    engine::GpuDecoder dec(test::context(), m);
    std::vector<engine::TexelQuery> q;
    for (uint32_t n = 0; n < 40; ++n) {
        engine::TexelQuery t;
        t.x = n % 10;
        t.y = (3 * n) % 10;
        t.light = n % 4;
        t.view = n % 3;
        t.light_dir = {0.03f * float(n), 0.15f * float(n) - 3.f};
        t.view_dir = {1.4f - 0.03f * float(n), 0.1f * float(n)};
        q.push_back(t);
    }
    const auto v = dec.values(q);
    const auto rgbs = dec.rgb_sampled(q);
    const auto rgbd = dec.rgb(q);
    for (size_t n = 0; n < q.size(); ++n) {
        for (size_t c = 0; c < 3; ++c)
            CHECK(v[3 * n + c] == Approx(ev.value(c, q[n].x, q[n].y, q[n].light, q[n].view)).epsilon(1e-4).margin(1e-4));
        float a[3], b[3];
        ev.rgb(q[n].x, q[n].y, q[n].light, q[n].view, a);
        ev.rgb_at(q[n].x, q[n].y, q[n].light_dir, q[n].view_dir, b);
        for (int c = 0; c < 3; ++c) {
            CHECK(rgbs[3 * n + c] == Approx(a[c]).epsilon(1e-4).margin(1e-6));
            CHECK(rgbd[3 * n + c] == Approx(b[c]).epsilon(1e-3).margin(1e-6));
        }
    }
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("GPU decode of ratio-chroma materials (spec 6.11) equals the CPU evaluator, linear and log, any offset") {
    std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    INFO("seed " << seed);
    for (int run = 0; run < 3; ++run) {  // linear and log at the default offset, linear at e = 0.1 (--chroma-offset)
        const bool log = run == 1;
        Material m = test::random_material(13, 7, 4, 3, 5, 6, 2, 20, seed + run);
        m.pre.log = log;
        m.pre.ratio_chroma = true;
        if (run == 2) m.pre.log_epsilon = 0.1f;
        INFO("log " << log << ", e " << m.pre.log_epsilon);
        Material plain = m;
        plain.pre.ratio_chroma = false;
        const Evaluator ev(m), ep(plain);
        engine::GpuDecoder dec(test::context(), m);
        engine::Rng rng(seed ^ 77);
        const auto q = test::random_queries(rng, 120, 13, 7, 5, 6, true);
        const auto rgbs = dec.rgb_sampled(q);
        const auto rgbd = dec.rgb(q);
        double differs = 0;
        for (size_t n = 0; n < q.size(); ++n) {
            const auto& t = q[n];
            float a[3], b[3], c[3];
            ev.rgb(t.x, t.y, t.light, t.view, a);
            ev.rgb_at(t.x, t.y, t.light_dir, t.view_dir, b);
            ep.rgb(t.x, t.y, t.light, t.view, c);
            for (int ch = 0; ch < 3; ++ch) {
                CHECK(rgbs[3 * n + ch] == Approx(a[ch]).epsilon(1e-4).margin(1e-5));
                CHECK(rgbd[3 * n + ch] == Approx(b[ch]).epsilon(1e-3).margin(1e-5));
                differs = std::max(differs, double(std::fabs(a[ch] - c[ch])));
            }
        }
        CHECK(differs > 1e-3);  // the ratio transform is in effect
    }
    CHECK(test::context().validation_errors() == 0);
}

TEST_CASE("GPU decode of a border-refitted file (issue 14) equals the CPU evaluator") {
    // The refit changes values only (spec 9.1): its file is read and decoded as any other.
    std::random_device rd;
    const uint64_t seed = (uint64_t(rd()) << 32) ^ rd();
    INFO("seed " << seed);
    const Material m = test::random_material(20, 20, 10, 10, 9, 7, 2, 40, seed);
    const uint64_t N = uint64_t(10) * 10 * 9 * 7, P = 4;
    engine::Rng rng(seed ^ 5);
    std::array<std::vector<float>, 3> data;
    for (auto& d : data) {
        d.resize(P * N);
        for (auto& x : d) x = float(rng.normal());
    }
    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        for (int s = 0; s < 3; ++s)
            if (out[s]) std::copy(data[s].begin() + first * N, data[s].begin() + (first + count) * N, out[s]);
    };
    const Material refit = engine::refit_border([] { return engine::make_reference_kernels(); }, m, {0, 1, 2},
                                                reader, 2, 3.0, 0);
    CHECK(refit.channels[0].values != m.channels[0].values);
    const std::vector<uint8_t> bytes = write_material_memory(refit);
    const Material back = read_material_memory(bytes.data(), bytes.size());
    const Evaluator ev(back);
    engine::GpuDecoder dec(test::context(), back);
    const auto q = test::random_queries(rng, 150, 20, 20, 9, 7, false);
    const auto vals = dec.values(q);
    const auto rgbs = dec.rgb_sampled(q);
    for (size_t n = 0; n < q.size(); ++n) {
        const auto& t = q[n];
        for (size_t ch = 0; ch < 3; ++ch)
            CHECK(vals[3 * n + ch] == Approx(ev.value(ch, t.x, t.y, t.light, t.view)).epsilon(1e-4).margin(1e-4));
        float a[3];
        ev.rgb(t.x, t.y, t.light, t.view, a);
        for (int ch = 0; ch < 3; ++ch) CHECK(rgbs[3 * n + ch] == Approx(a[ch]).epsilon(1e-4).margin(1e-6));
    }
    CHECK(test::context().validation_errors() == 0);
}
