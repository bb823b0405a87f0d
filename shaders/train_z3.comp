#version 450
#extension GL_GOOGLE_include_directive : require
// Algorithm 1, line 16, mode 3 of the joint angular kind (spec 6.9): Z3 = sum_i M_ik A12 S_(3)^T
// over the kept coefficients, as gathers from host-built lists (see train_shared.h). One invocation
// per (group = (k, l3), row); deterministic (a fixed summation order, no atomics).
#include "train_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer A12 { float a12[]; };
layout(std430, binding = 1) readonly buffer Off { uint off[]; };    // groups + 1 offsets (absolute)
layout(std430, binding = 2) readonly buffer Base { uint base[]; };  // A12 index of (tensor, l1, l2, 0)
layout(std430, binding = 3) readonly buffer W { float w[]; };       // M_ik * s per entry
layout(std430, binding = 4) writeonly buffer Out { float y[]; };
layout(push_constant) uniform P { TrainZ3Params p; };

void main() {
    const uint row = gl_GlobalInvocationID.x;
    const uint g = gl_GlobalInvocationID.y;
    if (row >= p.R3 || g >= p.groups) return;
    const uint gg = p.group_first + g;
    float acc = 0.0;
    for (uint e = off[gg]; e < off[gg + 1u]; ++e) acc += w[e] * a12[base[e] + p.s12 * row];
    y[g * p.R3 + row] = acc;
}
