// GPU texel decoding: uploads the material's GPU layout once, answers query batches.
#include "btfz/engine/decoder.hpp"

#include <algorithm>
#include <stdexcept>

#include "btfz/gpu_layout.hpp"
#include "btfz/interp.hpp"
#include "btfz_shared.h"

namespace btfz::engine {

GpuDecoder::GpuDecoder(Context& ctx, const Material& m) : ctx_(ctx), m_(m) {
    // Each invocation walks one channel of one patch; lavapipe caps one invocation at 65535 loop
    // iterations in all (measured: wrong values beyond), so patches near that count are refused.
    for (const auto& c : m.channels)
        for (size_t p = 0; p < c.counts.size(); ++p)
            if (c.counts[p] > 65000)
                throw std::invalid_argument(std::string("GPU decode: channel ") + c.name + " patch " +
                                            std::to_string(p) + " holds " + std::to_string(c.counts[p]) +
                                            " coefficients; the limit is 65000 (use the CPU evaluator)");
    const auto words = pack_gpu_material(m);
    if (words.size() * 4 > ctx.info().max_storage_buffer_range)
        throw std::invalid_argument("material needs " + std::to_string(words.size() * 4) +
                                    " bytes in one storage buffer; the device allows " +
                                    std::to_string(ctx.info().max_storage_buffer_range));
    material_ = Buffer(ctx, words.size() * 4);
    material_.upload(words.data(), words.size() * 4);
}

std::vector<float> GpuDecoder::run(const std::vector<TexelQuery>& q, uint32_t mode) {
    std::vector<float> out(q.size() * 3);
    if (q.empty()) return out;
    const uint32_t nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    std::vector<gpu::DecodeQuery> g(q.size());
    for (size_t i = 0; i < q.size(); ++i) {
        if (q[i].x >= m_.width || q[i].y >= m_.height)
            throw std::out_of_range("texel (" + std::to_string(q[i].x) + ", " + std::to_string(q[i].y) +
                                    ") outside the " + std::to_string(m_.width) + " x " +
                                    std::to_string(m_.height) + " material");
        if (mode < 2 && (q[i].light >= nL || q[i].view >= nV))
            throw std::out_of_range("light/view index outside the direction tables");
        g[i].x = q[i].x;
        g[i].y = q[i].y;
        g[i].l = q[i].light;
        g[i].v = q[i].view;
        float lv[3], vv[3];
        direction_to_vector(q[i].light_dir, lv);
        direction_to_vector(q[i].view_dir, vv);
        g[i].lx = lv[0]; g[i].ly = lv[1]; g[i].lz = lv[2];
        g[i].vx = vv[0]; g[i].vy = vv[1]; g[i].vz = vv[2];
    }
    Buffer qb(ctx_, g.size() * sizeof(gpu::DecodeQuery)), ob(ctx_, g.size() * 16);
    qb.upload(g.data(), g.size() * sizeof(gpu::DecodeQuery));
    gpu::DecodeParams p{uint32_t(g.size()), mode, 0, 0};
    const Pipeline& pl = ctx_.pipeline("decode", 3, sizeof(p));
    Context::Recorder rec(ctx_);
    rec.dispatch(pl, {{&material_}, {&qb}, {&ob}}, &p, uint32_t((g.size() + 63) / 64), 3);
    if (mode != 0) {
        rec.barrier();
        const Pipeline& rgb = ctx_.pipeline("decode_rgb", 2, sizeof(p));
        rec.dispatch(rgb, {{&material_}, {&ob}}, &p, uint32_t((g.size() + 63) / 64));
    }
    rec.submit_and_wait();
    std::vector<float> raw(g.size() * 4);
    ob.download(raw.data(), raw.size() * 4);
    for (size_t i = 0; i < g.size(); ++i)
        for (int c = 0; c < 3; ++c) out[3 * i + c] = raw[4 * i + c];
    return out;
}

std::vector<float> GpuDecoder::values(const std::vector<TexelQuery>& q) { return run(q, 0); }
std::vector<float> GpuDecoder::rgb_sampled(const std::vector<TexelQuery>& q) { return run(q, 1); }
std::vector<float> GpuDecoder::rgb(const std::vector<TexelQuery>& q) { return run(q, 2); }

}  // namespace btfz::engine
