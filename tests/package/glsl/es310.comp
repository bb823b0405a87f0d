#version 310 es
#extension GL_GOOGLE_include_directive : require
// GLSL ES 3.10 compute (default precision highp).
layout(local_size_x = 64) in;
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"
layout(std430, binding = 1) writeonly buffer Out { vec4 rgb_out[]; };
void main() {
    uint i = gl_GlobalInvocationID.x, w = BTFZ_WORD(BTFZ_GPU_WIDTH);
    rgb_out[i] = vec4(btfz_rgb(i % w, i / w, vec3(0, 0, 1), vec3(0, 0.6, 0.8)), btfz_rgb_sampled(0u, 0u, 0u, 0u).x);
}
