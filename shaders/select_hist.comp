#version 450
#extension GL_GOOGLE_include_directive : require
// Radix-select histogram pass: counts, per segment, the next digit of the key among elements
// whose higher digits match the prefix decided so far. Passes 0-2 split the 31 bits of |s|
// (11+10+10), passes 3-4 the 24-bit inverted location (12+12), the latter only where ties at the
// threshold |s| must be broken.
#include "btfz_shared.h"
#include "select_common.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer S { float s[]; };
layout(std430, binding = 1) readonly buffer State { SelectState st[]; };
layout(std430, binding = 2) buffer Hist { uint hist[]; };
layout(push_constant) uniform P { SelectParams p; };

shared uint sh[BTFZ_HIST_BINS];

void main() {
    const uint seg = gl_WorkGroupID.y;
    const uint lid = gl_LocalInvocationID.x;
    const SelectState state = st[seg];
    if (p.pass >= 3u && state.need_ties == 0u) return;  // uniform over the workgroup
    for (uint b = lid; b < BTFZ_HIST_BINS; b += 64u) sh[b] = 0u;
    barrier();
    const uint base = gl_WorkGroupID.x * 64u * BTFZ_HIST_ITEMS;
    for (uint it = 0u; it < BTFZ_HIST_ITEMS; ++it) {
        const uint e = base + it * 64u + lid;
        if (e >= p.N) break;
        const uint bits = abs_key(s[seg * p.N + e]);
        const uint ik = idx_key(e);
        uint digit = 0xffffffffu;
        if (p.pass == 0u) digit = bits >> 20;
        else if (p.pass == 1u) { if ((bits >> 20) == state.prefix) digit = (bits >> 10) & 1023u; }
        else if (p.pass == 2u) { if ((bits >> 10) == state.prefix) digit = bits & 1023u; }
        else if (p.pass == 3u) { if (bits == state.t_abs) digit = ik >> 12; }
        else { if (bits == state.t_abs && (ik >> 12) == state.prefix) digit = ik & 4095u; }
        if (digit != 0xffffffffu) atomicAdd(sh[digit], 1u);
    }
    barrier();
    for (uint b = lid; b < BTFZ_HIST_BINS; b += 64u)
        if (sh[b] != 0u) atomicAdd(hist[seg * BTFZ_HIST_BINS + b], sh[b]);
}
