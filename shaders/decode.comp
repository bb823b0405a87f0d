#version 450
#extension GL_GOOGLE_include_directive : require
// Batched texel decoding through the public include btfz_decode.glsl.
// mode 0: normalised values of all three slots at sampled (l, v) -> out[4q .. 4q+2]
// mode 1: linear RGB at sampled (l, v); mode 2: linear RGB at arbitrary directions.
#include "btfz_shared.h"
#define BTFZ_SET 0
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer Q { DecodeQuery queries[]; };
layout(std430, binding = 2) writeonly buffer O { vec4 outv[]; };
layout(push_constant) uniform P { DecodeParams p; };

void main() {
    const uint q = gl_GlobalInvocationID.x;
    if (q >= p.count) return;
    const DecodeQuery d = queries[q];
    vec3 r = vec3(0.0);
    if (p.mode == 0u) {
        // Unrolled on purpose: see btfz_rgb_sampled in btfz_decode.glsl.
        if (btfz_has(0u)) r.x = btfz_value(0u, d.x, d.y, d.l, d.v);
        if (btfz_has(1u)) r.y = btfz_value(1u, d.x, d.y, d.l, d.v);
        if (btfz_has(2u)) r.z = btfz_value(2u, d.x, d.y, d.l, d.v);
    } else if (p.mode == 1u) {
        r = btfz_rgb_sampled(d.x, d.y, d.l, d.v);
    } else {
        r = btfz_rgb(d.x, d.y, vec3(d.lx, d.ly, d.lz), vec3(d.vx, d.vy, d.vz));
    }
    outv[q] = vec4(r, 0.0);
}
