#version 450
#extension GL_GOOGLE_include_directive : require
// examples/vulkan_decode: one texel query per invocation through the public include.
// Binding 0: the material's words (btfz_get_gpu_words), declared by the include;
// binding 1: queries; binding 2: linear RGB out. light.w 0: at sampled (l, v); 1: at the directions (Eq. 1).
// Software rasterisers cap the loop iterations of one invocation (lavapipe: 65535 in all); this
// example evaluates the three channels in one invocation, which suits small materials like the
// conformance files (the engine's decode.comp runs one channel per invocation instead).
layout(local_size_x = 64) in;
#define BTFZ_SET 0
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"

struct Query {
    uvec4 texel_lv;  // x, y, l, v
    vec4 light;      // unit vector, tangent frame; w selects the query's kind
    vec4 view;
};
layout(std430, set = 0, binding = 1) readonly buffer Queries { Query queries[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Results { vec4 rgb[]; };
layout(push_constant) uniform Push { uint count; } pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    vec3 c = q.light.w == 0.0 ? btfz_rgb_sampled(q.texel_lv.x, q.texel_lv.y, q.texel_lv.z, q.texel_lv.w)
                           : btfz_rgb(q.texel_lv.x, q.texel_lv.y, q.light.xyz, q.view.xyz);
    rgb[i] = vec4(c, 1.0);
}
