#version 450
#extension GL_GOOGLE_include_directive : require
// One n-mode product of a batch of 4D tensors (input length n, output length m of the mode), the building block of projection (S = X x_j U_j^T)
// and reconstruction. Each invocation computes 4 output atoms i x 4 columns (a, b) with vec4 loads
// of the (row-padded) matrix: 16 FMAs per 2 loads, the shape that runs best on lavapipe.
#include "btfz_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { float x[]; };
layout(std430, binding = 1) writeonly buffer Out { float y[]; };
layout(std430, binding = 2) readonly buffer Mat { vec4 m[]; };
layout(std430, binding = 3) readonly buffer Map { uint map[]; };  // per output t: in index, mat index
layout(push_constant) uniform P { ModeProductParams p; };

void main() {
    const uint t = gl_GlobalInvocationID.z;
    const uint cols = p.A * p.B;
    const uint c0 = gl_GlobalInvocationID.x * 4u;
    const uint i0 = gl_GlobalInvocationID.y * 4u;
    if (c0 >= cols || i0 >= p.m || t >= p.count) return;
    const uint in_base = map[2u * t] * p.in_stride;
    const uint mat_index = map[2u * t + 1u];
    if (p.one_mat != 0u && mat_index != p.mat_first) return;  // uniform over the workgroup (one t)
    const uint mat_base = (mat_index - p.mat_first) * p.n * (p.n4 / 4u);
    const uint out_base = t * p.out_stride;

    vec4 acc0 = vec4(0), acc1 = vec4(0), acc2 = vec4(0), acc3 = vec4(0);  // acc[c][i]
    uint col_base[4];
    for (uint c = 0u; c < 4u; ++c) {
        const uint cc = min(c0 + c, cols - 1u);
        const uint a = cc % p.A, b = cc / p.A;
        col_base[c] = in_base + a + p.A * p.n * b;
    }
    const uint nq = p.n4 / 4u;
    const uint iq = i0 / 4u;
    for (uint j = 0u; j < p.n; ++j) {
        const vec4 w = m[mat_base + j * nq + iq];
        const uint off = p.A * j;
        const float x0 = x[col_base[0] + off];
        const float x1 = x[col_base[1] + off];
        const float x2 = x[col_base[2] + off];
        const float x3 = x[col_base[3] + off];
        acc0 += x0 * w;
        acc1 += x1 * w;
        acc2 += x2 * w;
        acc3 += x3 * w;
    }
    vec4 acc[4] = vec4[4](acc0, acc1, acc2, acc3);
    for (uint c = 0u; c < 4u; ++c) {
        const uint cc = c0 + c;
        if (cc >= cols) break;
        const uint a = cc % p.A, b = cc / p.A;
        const uint ob = out_base + a + p.A * p.m * b;
        for (uint i = 0u; i < 4u; ++i)
            if (i0 + i < p.m) y[ob + p.A * (i0 + i)] = acc[c][i];
    }
}
