#version 450
#extension GL_GOOGLE_include_directive : require
// Algorithm 2, lines 10-13 (spec "Membership"): fewest coefficients among the dictionaries that
// reached epsilon (ties: least error, then lowest index); if none did, the least error.
#include "btfz_shared.h"
#include "ff.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Result { DecideResult res[]; };
layout(std430, binding = 1) writeonly buffer Member { uint member[]; };
layout(push_constant) uniform P { DecideParams p; };

void main() {
    const uint pt = gl_GlobalInvocationID.x;
    if (pt * p.K >= p.segments) return;
    int best = -1;
    for (uint k = 0u; k < p.K; ++k) {
        const DecideResult r = res[pt * p.K + k];
        if (r.reached == 0u) continue;
        if (best < 0) { best = int(k); continue; }
        const DecideResult b = res[pt * p.K + uint(best)];
        if (r.count < b.count ||
            (r.count == b.count && ff_lt(vec2(r.err_hi, r.err_lo), vec2(b.err_hi, b.err_lo))))
            best = int(k);
    }
    if (best < 0) {
        best = 0;
        for (uint k = 1u; k < p.K; ++k) {
            const DecideResult r = res[pt * p.K + k];
            const DecideResult b = res[pt * p.K + uint(best)];
            if (ff_lt(vec2(r.err_hi, r.err_lo), vec2(b.err_hi, b.err_lo))) best = int(k);
        }
    }
    member[pt] = uint(best);
}
