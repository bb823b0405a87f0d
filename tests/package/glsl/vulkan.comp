#version 450
#extension GL_GOOGLE_include_directive : require
// Vulkan compute: the include declares the buffer at (BTFZ_SET, BTFZ_BINDING).
layout(local_size_x = 64) in;
#define BTFZ_SET 1
#define BTFZ_BINDING 2
#include "btfz_decode.glsl"
layout(std430, set = 0, binding = 0) writeonly buffer Out { vec4 rgb_out[]; };
void main() {
    uint i = gl_GlobalInvocationID.x, w = BTFZ_WORD(BTFZ_GPU_WIDTH);
    rgb_out[i] = vec4(btfz_rgb(i % w, i / w, vec3(0, 0, 1), vec3(0, 0.6, 0.8)),
                      btfz_value(0u, 0u, 0u, 0u, 0u) + btfz_rgb_sampled(0u, 0u, 0u, 0u).x);
}
