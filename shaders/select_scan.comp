#version 450
#extension GL_GOOGLE_include_directive : require
// Radix-select scan: per segment, finds the digit bin holding the r-th largest remaining key and
// narrows the prefix. After pass 2 the threshold |s| is known; if every element sharing it is
// needed, no tie-break passes run.
#include "btfz_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) buffer State { SelectState st[]; };
layout(std430, binding = 1) readonly buffer Hist { uint hist[]; };
layout(push_constant) uniform P { SelectParams p; };

void main() {
    const uint seg = gl_GlobalInvocationID.x;
    if (seg >= p.segments) return;
    SelectState state = st[seg];
    if (p.pass >= 3u && state.need_ties == 0u) return;
    uint r = (p.pass == 0u) ? p.tau : state.remaining;
    const uint nb = (p.pass == 0u) ? 2048u : (p.pass <= 2u ? 1024u : 4096u);
    uint acc = 0u;
    uint b = nb - 1u;
    uint h = 0u;
    for (;; --b) {
        h = hist[seg * BTFZ_HIST_BINS + b];
        if (acc + h >= r || b == 0u) break;
        acc += h;
    }
    r -= acc;
    if (p.pass == 0u) {
        state.prefix = b;
    } else if (p.pass == 1u) {
        state.prefix = (state.prefix << 10) | b;
    } else if (p.pass == 2u) {
        state.t_abs = (state.prefix << 10) | b;
        state.need_ties = (h == r) ? 0u : 1u;
        state.t_idx = 0u;
        state.prefix = 0u;
    } else if (p.pass == 3u) {
        state.prefix = b;
    } else {
        state.t_idx = (state.prefix << 12) | b;
    }
    state.remaining = r;
    st[seg] = state;
}
