#version 450
#extension GL_GOOGLE_include_directive : require
// Gathers, per segment, exactly the tau elements whose key reaches the threshold (any order).
#include "btfz_shared.h"
#include "select_common.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer S { float s[]; };
layout(std430, binding = 1) buffer State { SelectState st[]; };
layout(std430, binding = 2) writeonly buffer Cand { uvec2 cand[]; };  // (location, value bits)
layout(push_constant) uniform P { SelectParams p; };

void main() {
    const uint seg = gl_WorkGroupID.y;
    const uint lid = gl_LocalInvocationID.x;
    const uint t_abs = st[seg].t_abs, t_idx = st[seg].t_idx;
    const uint base = gl_WorkGroupID.x * 64u * BTFZ_HIST_ITEMS;
    for (uint it = 0u; it < BTFZ_HIST_ITEMS; ++it) {
        const uint e = base + it * 64u + lid;
        if (e >= p.N) break;
        const float v = s[seg * p.N + e];
        const uint bits = abs_key(v);
        if (bits > t_abs || (bits == t_abs && idx_key(e) >= t_idx)) {
            const uint slot = atomicAdd(st[seg].counter, 1u);
            if (slot < p.tau) cand[seg * p.tau + slot] = uvec2(e, floatBitsToUint(v));
        }
    }
}
