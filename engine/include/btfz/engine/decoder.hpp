// Texel decoding on the device through shaders/btfz_decode.glsl: many queries per dispatch.
#pragma once

#include <vector>

#include "btfz/engine/context.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

struct TexelQuery {
    uint32_t x = 0, y = 0;
    uint32_t light = 0, view = 0;   // sampled indices (values, rgb_sampled)
    Direction light_dir, view_dir;  // arbitrary directions (rgb)
};

class GpuDecoder {
public:
    GpuDecoder(Context& ctx, const Material& m);
    // Normalised channel values, 3 per query (slots Y,U,V / R,G,B; absent slots 0).
    std::vector<float> values(const std::vector<TexelQuery>& q);
    // Linear RGB, 3 per query, at sampled directions / at arbitrary directions (Eq. 1).
    std::vector<float> rgb_sampled(const std::vector<TexelQuery>& q);
    std::vector<float> rgb(const std::vector<TexelQuery>& q);

private:
    std::vector<float> run(const std::vector<TexelQuery>& q, uint32_t mode);
    Context& ctx_;
    const Material& m_;
    Buffer material_;
};

}  // namespace btfz::engine
