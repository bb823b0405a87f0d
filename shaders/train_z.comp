#version 450
#extension GL_GOOGLE_include_directive : require
// Algorithm 1, line 16, the part specific to training: Z(j,k) = sum_i M_ik X_(j) (kron of the other
// U) S_(j)^T. S has tau nonzeros, so only tau fibres of each partial projection P_j are needed;
// each is one contraction over a single mode of A12 or B34 (see train_shared.h). One invocation per
// fibre element; the host adds out into Z(j,k)[r, l_j] (tau * sum_n values per pair).
#include "train_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer A12 { float a12[]; };
layout(std430, binding = 1) readonly buffer B34 { float b34[]; };
layout(std430, binding = 2) readonly buffer Dict { float u[]; };   // U(j,k)[r,a] at off_j + k*n*n + a*n + r
layout(std430, binding = 3) readonly buffer Loc { uint loc[]; };   // [t * tau + c]
layout(std430, binding = 4) readonly buffer W { float w[]; };      // [t * tau + c] = M_ik * s
layout(std430, binding = 5) readonly buffer Pair { uint pair[]; }; // [2t] = tensor of A12/B34, [2t+1] = k
layout(std430, binding = 6) writeonly buffer Out { float y[]; };
layout(push_constant) uniform P { TrainZParams p; };

void main() {
    const uint e = gl_GlobalInvocationID.x;
    const uint t = gl_GlobalInvocationID.y;
    if (e >= p.tau * p.sum_n || t >= p.pairs) return;
    const uint c = e / p.sum_n;
    uint r = e - c * p.sum_n;
    const uint k = pair[2u * t + 1u];
    const uint L = loc[t * p.tau + c];
    const uint s12 = p.m1 * p.m2;
    const uint l1 = L % p.m1;
    const uint l2 = (L / p.m1) % p.m2;
    const uint l3 = (L / s12) % p.a3;
    const uint l4 = L / (s12 * p.a3);
    const uint base_a = pair[2u * t] * p.Na;
    const uint base_b = pair[2u * t] * p.Nb;
    float acc = 0.0;
    if (r < p.m1) {
        // P_1[r, l2, l3, l4] = sum_i2 B34[r, i2, l3, l4] U2[i2, l2]
        const uint b = base_b + r + s12 * (l3 + p.a3 * l4);
        const uint ub = p.u_off1 + k * p.m2 * p.m2 + l2 * p.m2;
        for (uint i = 0u; i < p.m2; ++i) acc += b34[b + p.m1 * i] * u[ub + i];
    } else if ((r -= p.m1) < p.m2) {
        // P_2[l1, r, l3, l4] = sum_i1 B34[i1, r, l3, l4] U1[i1, l1]
        const uint b = base_b + p.m1 * r + s12 * (l3 + p.a3 * l4);
        const uint ub = k * p.m1 * p.m1 + l1 * p.m1;
        for (uint i = 0u; i < p.m1; ++i) acc += b34[b + i] * u[ub + i];
    } else if ((r -= p.m2) < p.R3) {
        // P_3[l1, l2, r, l4] = sum_i4 A12[l1, l2, r, i4] U4[i4, l4] (joint: R4 = 1, U4 = 1)
        const uint b = base_a + l1 + p.m1 * l2 + s12 * r;
        const uint ub = p.u_off3 + k * p.R4 * p.R4 + l4 * p.R4;
        for (uint i = 0u; i < p.R4; ++i) acc += a12[b + s12 * p.R3 * i] * u[ub + i];
    } else {
        r -= p.R3;
        // P_4[l1, l2, l3, r] = sum_i3 A12[l1, l2, i3, r] U3[i3, l3] (separable only: R3 = a3)
        const uint b = base_a + l1 + p.m1 * l2 + s12 * p.R3 * r;
        const uint ub = p.u_off2 + k * p.R3 * p.a3 + l3 * p.R3;
        for (uint i = 0u; i < p.R3; ++i) acc += a12[b + s12 * i] * u[ub + i];
    }
    y[(t * p.tau + c) * p.sum_n + e - c * p.sum_n] = w[t * p.tau + c] * acc;
}
