#version 450
#extension GL_GOOGLE_include_directive : require
// Orders each segment's tau candidates by decreasing |s| (ties: lower location first) by counting,
// for each candidate, the candidates ranked before it: O(tau^2), deterministic, any tau.
#include "btfz_shared.h"
#include "select_common.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Cand { uvec2 cand[]; };
layout(std430, binding = 1) writeonly buffer Sorted { uvec2 sorted[]; };
layout(push_constant) uniform P { SelectParams p; };

void main() {
    const uint q = gl_GlobalInvocationID.x;
    const uint seg = gl_GlobalInvocationID.y;
    if (q >= p.tau) return;
    const uint base = seg * p.tau;
    const uvec2 c = cand[base + q];
    const uint kb = abs_key(uintBitsToFloat(c.y)), ki = idx_key(c.x);
    uint rank = 0u;
    for (uint r = 0u; r < p.tau; ++r) {
        const uvec2 o = cand[base + r];
        const uint ob = abs_key(uintBitsToFloat(o.y)), oi = idx_key(o.x);
        rank += (ob > kb || (ob == kb && oi > ki)) ? 1u : 0u;
    }
    sorted[base + rank] = c;
}
