#version 450
#extension GL_GOOGLE_include_directive : require
// Error change when the z-th coefficient (in selection order) joins the kept set:
//   energy model: -s_z^2 (orthonormal dictionaries, Parseval);
//   Gram model:   s_z^2 (G_zz - 2) + 2 s_z sum_{q<z} s_q G_qz, exact ||X - D s||^2 for any dictionary,
//   with G_qz the product over the four modes of (U_j^T U_j)[l_j(q), l_j(z)].
#include "btfz_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Sorted { uvec2 sorted[]; };
layout(std430, binding = 1) readonly buffer Gram { float gram[]; };
layout(std430, binding = 2) writeonly buffer Delta { float delta[]; };
layout(push_constant) uniform P { DecideParams p; };

float gram_entry(uint k, uint a, uint b) {
    uint n[4] = uint[4](p.m1, p.m2, p.nL, p.nV);
    uint off = 0u;
    float g = 1.0;
    for (uint j = 0u; j < 4u; ++j) {
        const uint aj = a % n[j], bj = b % n[j];
        a /= n[j];
        b /= n[j];
        g *= gram[off + (k * n[j] + bj) * n[j] + aj];
        off += p.K * n[j] * n[j];
    }
    return g;
}

void main() {
    const uint z = gl_GlobalInvocationID.x;
    const uint seg = gl_GlobalInvocationID.y;
    if (z >= p.tau) return;
    const uint base = seg * p.tau;
    const uvec2 c = sorted[base + z];
    const float s = uintBitsToFloat(c.y);
    float d;
    if (p.gram == 0u) {
        d = -s * s;
    } else {
        const uint k = seg % p.K;
        float cross = 0.0;
        for (uint q = 0u; q < z; ++q) {
            const uvec2 o = sorted[base + q];
            cross += uintBitsToFloat(o.y) * gram_entry(k, o.x, c.x);
        }
        d = s * s * (gram_entry(k, c.x, c.x) - 2.0) + 2.0 * s * cross;
    }
    delta[base + z] = d;
}
