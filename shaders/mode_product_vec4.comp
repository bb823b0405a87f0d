#version 450
#extension GL_GOOGLE_include_directive : require
// mode_product.comp for A % 4 == 0: the four columns of an invocation are consecutive a with the
// same b, so the tensor is read and written as vec4 too (modes 3 and 4 of the UBO2014 shape, which
// carry 94% of the projection's FLOPs).
#include "btfz_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer In { vec4 x[]; };
layout(std430, binding = 1) writeonly buffer Out { vec4 y[]; };
layout(std430, binding = 2) readonly buffer Mat { vec4 m[]; };
layout(std430, binding = 3) readonly buffer Map { uint map[]; };
layout(push_constant) uniform P { ModeProductParams p; };

void main() {
    const uint t = gl_GlobalInvocationID.z;
    const uint Aq = p.A / 4u;
    const uint colq = gl_GlobalInvocationID.x;  // group of 4 consecutive a
    const uint i0 = gl_GlobalInvocationID.y * 4u;
    if (colq >= Aq * p.B || i0 >= p.m || t >= p.count) return;
    const uint aq = colq % Aq, b = colq / Aq;
    const uint in_base = (map[2u * t] * p.in_stride) / 4u + aq + Aq * p.n * b;
    const uint mat_index = map[2u * t + 1u];
    if (p.one_mat != 0u && mat_index != p.mat_first) return;  // uniform over the workgroup (one t)
    const uint mat_base = (mat_index - p.mat_first) * p.n * (p.n4 / 4u);
    const uint nq = p.n4 / 4u, iq = i0 / 4u;
    vec4 acc0 = vec4(0), acc1 = vec4(0), acc2 = vec4(0), acc3 = vec4(0);  // acc[i][a]
    for (uint j = 0u; j < p.n; ++j) {
        const vec4 w = m[mat_base + j * nq + iq];
        const vec4 xv = x[in_base + Aq * j];
        acc0 += xv * w.x;
        acc1 += xv * w.y;
        acc2 += xv * w.z;
        acc3 += xv * w.w;
    }
    const uint ob = (t * p.out_stride) / 4u + aq + Aq * p.m * b;
    y[ob + Aq * i0] = acc0;
    if (i0 + 1u < p.m) y[ob + Aq * (i0 + 1u)] = acc1;
    if (i0 + 2u < p.m) y[ob + Aq * (i0 + 2u)] = acc2;
    if (i0 + 3u < p.m) y[ob + Aq * (i0 + 3u)] = acc3;
}
