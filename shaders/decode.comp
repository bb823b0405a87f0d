#version 450
#extension GL_GOOGLE_include_directive : require
// Batched texel decoding through the public include btfz_decode.glsl, one channel per invocation
// (y = slot), because lavapipe caps the loop iterations of one invocation at 65535 in all.
// mode 0: normalised value at sampled (l, v); mode 1: denormalised log value at sampled (l, v);
// mode 2: denormalised log value at arbitrary directions (Eq. 1). decode_rgb.comp then turns
// modes 1 and 2 into linear RGB.
#include "btfz_shared.h"
#define BTFZ_SET 0
#define BTFZ_BINDING 0
#include "btfz_decode.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer Q { DecodeQuery queries[]; };
layout(std430, binding = 2) writeonly buffer O { float outv[]; };
layout(push_constant) uniform P { DecodeParams p; };

void main() {
    const uint q = gl_GlobalInvocationID.x;
    const uint slot = gl_GlobalInvocationID.y;
    if (q >= p.count) return;
    const DecodeQuery d = queries[q];
    float r = 0.0;
    if (p.mode == 0u) {
        if (btfz_has(slot)) r = btfz_value(slot, d.x, d.y, d.l, d.v);
    } else if (p.mode == 1u) {
        r = btfz_log_sampled(slot, d.x, d.y, d.l, d.v);
    } else {
        r = btfz_log(slot, d.x, d.y, vec3(d.lx, d.ly, d.lz), vec3(d.vx, d.vy, d.vz));
    }
    outv[4u * q + slot] = r;
}
