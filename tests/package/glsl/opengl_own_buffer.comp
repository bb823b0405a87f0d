#version 450
#extension GL_GOOGLE_include_directive : require
// OpenGL 4.50 compute, reading the words from a buffer the shader declares itself (BTFZ_WORD).
layout(local_size_x = 64) in;
layout(std430, binding = 4) readonly buffer Material { uint words[]; } material;
#define BTFZ_WORD(i) material.words[i]
#include "btfz_decode.glsl"
layout(std430, binding = 0) writeonly buffer Out { vec4 rgb_out[]; };
void main() {
    uint i = gl_GlobalInvocationID.x, w = BTFZ_WORD(BTFZ_GPU_WIDTH);
    rgb_out[i] = vec4(btfz_to_rgb(vec3(btfz_log(0u, i % w, i / w, vec3(0, 0, 1), vec3(0, 0, 1)),
                                       btfz_log_sampled(1u, 0u, 0u, 0u, 0u), 0.0)), 1.0);
}
