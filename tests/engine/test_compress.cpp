// The compression stage end to end on a synthetic source: Vulkan and reference agree, and what the
// file decodes to matches the data points within the errors Algorithm 2 reported.
#include <catch2/catch.hpp>

#include <cmath>

#include "btfz/engine/compress.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "engine_fixture.hpp"

using namespace btfz;

TEST_CASE("compress_patches: Vulkan equals the reference, and the decoded file matches the data") {
    auto src = io::open_source("synth:leather,size=14x11,sampling=small,seed=3");
    const Preprocess pre = io::compute_statistics(*src, io::PreprocessOptions{});
    io::PatchStream stream(*src, pre, 5, 4);
    const Shape shape = stream.shape();
    const uint32_t P = stream.patch_count();
    REQUIRE(P == 3 * 3);  // edge patches: ceil(14/5) x ceil(11/4)

    std::vector<engine::ChannelPlan> plan;
    for (uint32_t c = 0; c < 3; ++c) {
        engine::ChannelPlan cp;
        cp.name = "YUV"[c];
        cp.slot = c;
        cp.ensemble = engine::random_orthonormal_ensemble(3, shape, 10 + c);
        cp.params.tau = c == 0 ? 300 : 80;
        cp.params.epsilon = 2e-3f;
        plan.push_back(cp);
    }
    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        stream.read(first, count, out[0], out[1], out[2]);
    };
    auto& ctx = test::context();
    const auto gpu = engine::compress_patches([&] { return engine::make_vulkan_kernels(ctx); }, P, shape, reader,
                                              plan, 4);
    const auto ref = engine::compress_patches([] { return engine::make_reference_kernels(); }, P, shape, reader,
                                              plan, 9);
    REQUIRE(gpu.size() == 3);
    for (size_t c = 0; c < 3; ++c) {
        CHECK(gpu[c].membership == ref[c].membership);
        CHECK(gpu[c].counts == ref[c].counts);
        CHECK(gpu[c].locations == ref[c].locations);
    }

    Material m;
    m.width = src->width();
    m.height = src->height();
    m.m1 = 5;
    m.m2 = 4;
    m.lights = src->lights();
    m.views = src->views();
    m.pre = pre;
    m.K = 3;
    m.channels = gpu;
    const auto bytes = write_material_memory(m);
    const Material back = read_material_memory(bytes.data(), bytes.size());
    const Evaluator ev(back);

    // Decoded values against the data points: the mean squared error per element of each channel
    // equals the mean error Algorithm 2 reported for the inner patches (fp16 values add a little).
    std::vector<float> Y(P * shape.size()), U(Y.size()), V(Y.size());
    stream.read(0, P, Y.data(), U.data(), V.data());
    const std::vector<float>* data[3] = {&Y, &U, &V};
    for (size_t c = 0; c < 3; ++c) {
        auto k = engine::make_reference_kernels();
        k->set_ensemble(plan[c].ensemble);
        std::vector<engine::PointCode> codes(P);
        k->encode(data[c]->data(), P, plan[c].params, codes.data());
        double reported = 0;
        for (uint32_t p : {0u, 1u, 3u, 4u}) reported += codes[p].error / 4;  // patches fully inside
        double err = 0;
        uint64_t n = 0;
        for (uint32_t y = 0; y < 8; ++y)
            for (uint32_t x = 0; x < 10; ++x)
                for (uint32_t l = 0; l < shape.nL; ++l)
                    for (uint32_t v = 0; v < shape.nV; ++v) {
                        const uint32_t p = x / 5 + 3 * (y / 4);
                        const float d = (*data[c])[p * shape.size() + shape.index(x % 5, y % 4, l, v)];
                        const float r = ev.value(c, x, y, l, v);
                        err += (double(d) - r) * (double(d) - r);
                        ++n;
                    }
        INFO("channel " << c << " decoded MSE " << err / n << ", reported " << reported);
        CHECK(err / n == Approx(reported).epsilon(0.05));
    }
}
