#version 450
#extension GL_GOOGLE_include_directive : require
// Dense float32 matrix product C = A B, the device's matrix-product ceiling for benchmarks.
// A column-major M x K (M % 4 == 0), B row-major K x N padded to N4, C column-major M x N.
// Each invocation: a 4 x 4 block of C from vec4 loads of A and B (16 FMAs per 2 loads); a
// workgroup covers 64 rows x 16 columns so the A and B blocks it streams are shared in cache.
#include "btfz_shared.h"

layout(local_size_x = 16, local_size_y = 4) in;
layout(std430, binding = 0) readonly buffer A { vec4 a[]; };
layout(std430, binding = 1) readonly buffer B { vec4 b[]; };
layout(std430, binding = 2) writeonly buffer C { vec4 c[]; };
layout(push_constant) uniform P { GemmParams p; };

void main() {
    const uint mq = gl_GlobalInvocationID.x;   // block of 4 rows
    const uint cq = gl_GlobalInvocationID.y;   // block of 4 columns
    if (mq * 4u >= p.M || cq * 4u >= p.N) return;
    const uint Mq = p.M / 4u, Nq = p.N4 / 4u;
    vec4 acc0 = vec4(0), acc1 = vec4(0), acc2 = vec4(0), acc3 = vec4(0);  // acc[col]
    for (uint k = 0u; k < p.K; ++k) {
        const vec4 av = a[mq + Mq * k];
        const vec4 bv = b[k * Nq + cq];
        acc0 += av * bv.x;
        acc1 += av * bv.y;
        acc2 += av * bv.z;
        acc3 += av * bv.w;
    }
    const uint c0 = cq * 4u;
    c[mq + Mq * c0] = acc0;
    if (c0 + 1u < p.N) c[mq + Mq * (c0 + 1u)] = acc1;
    if (c0 + 2u < p.N) c[mq + Mq * (c0 + 2u)] = acc2;
    if (c0 + 3u < p.N) c[mq + Mq * (c0 + 3u)] = acc3;
}
