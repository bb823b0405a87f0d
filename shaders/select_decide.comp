#version 450
#extension GL_GOOGLE_include_directive : require
// Algorithm 2, lines 4-8: accumulate the error coefficient by coefficient (float-float) from
// ||X||^2 and stop at the first count whose error reaches epsilon * N.
#include "btfz_shared.h"
#include "ff.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Delta { float delta[]; };
layout(std430, binding = 1) readonly buffer Norm { vec2 norm[]; };  // per data point, float-float
layout(std430, binding = 2) writeonly buffer Result { DecideResult res[]; };
layout(push_constant) uniform P { DecideParams p; };

void main() {
    const uint seg = gl_GlobalInvocationID.x;
    if (seg >= p.segments) return;
    const vec2 thr = vec2(p.threshold_hi, p.threshold_lo);
    vec2 e = norm[seg / p.K];
    uint n = 0u;
    uint reached = 0u;
    for (uint z = 0u; z < p.tau; ++z) {
        e = ff_add(e, delta[seg * p.tau + z]);
        n = z + 1u;
        if (p.early_stop != 0u && ff_le(e, thr)) {
            reached = 1u;
            break;
        }
    }
    if (p.early_stop == 0u) reached = ff_le(e, thr) ? 1u : 0u;
    DecideResult r;
    r.count = n;
    r.reached = reached;
    r.err_hi = e.x;
    r.err_lo = e.y;
    res[seg] = r;
}
