#version 450
#extension GL_GOOGLE_include_directive : require
// Error change when the z-th coefficient (in selection order) joins the kept set:
//   energy model: -s_z^2 (orthonormal dictionaries, Parseval);
//   Gram model:   s_z^2 (G_zz - 2) + 2 s_z sum_{q<z} s_q G_qz, exact ||X - D s||^2 for any dictionary,
//   with G_qz the product over the four modes of (U_j^T U_j)[l_j(q), l_j(z)] in the ModeDims view
//   (DecideParams m1, m2, nL, nV hold the atoms per mode: for the joint kind m1, m2, r, 1, so the
//   third factor is (J^T J)[l3(q), l3(z)] and the fourth 1).
#include "btfz_shared.h"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Sorted { uvec2 sorted[]; };
layout(std430, binding = 1) readonly buffer Gram { float gram[]; };
layout(std430, binding = 2) writeonly buffer Delta { float delta[]; };
layout(push_constant) uniform P { DecideParams p; };

// Written without a loop: lavapipe caps the loop iterations of one invocation at 65535 in all, and
// this runs inside the O(z) loop below.
float gram_entry(uint k, uint a, uint b) {
    const uint o2 = p.k_total * p.m1 * p.m1, o3 = o2 + p.k_total * p.m2 * p.m2, o4 = o3 + p.k_total * p.nL * p.nL;
    const uint a1 = a % p.m1, b1 = b % p.m1;
    a /= p.m1; b /= p.m1;
    const uint a2 = a % p.m2, b2 = b % p.m2;
    a /= p.m2; b /= p.m2;
    const uint a3 = a % p.nL, b3 = b % p.nL;
    const uint a4 = a / p.nL, b4 = b / p.nL;
    return gram[(k * p.m1 + b1) * p.m1 + a1] * gram[o2 + (k * p.m2 + b2) * p.m2 + a2] *
           gram[o3 + (k * p.nL + b3) * p.nL + a3] * gram[o4 + (k * p.nV + b4) * p.nV + a4];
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
        const uint k = p.k_offset + seg % p.K;
        float cross = 0.0;
        for (uint q = 0u; q < z; ++q) {
            const uvec2 o = sorted[base + q];
            cross += uintBitsToFloat(o.y) * gram_entry(k, o.x, c.x);
        }
        d = s * s * (gram_entry(k, c.x, c.x) - 2.0) + 2.0 * s * cross;
    }
    delta[base + z] = d;
}
