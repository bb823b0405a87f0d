// Struct layouts shared by the training backend (engine/src/train_vulkan.cpp) and its shaders.
#ifndef BTFZ_TRAIN_SHARED_H
#define BTFZ_TRAIN_SHARED_H

#include "btfz_shared.h"

#ifdef __cplusplus
namespace btfz::gpu {
#endif

// train_z.comp: for pair t (point, dictionary k = dict[t]) and kept coefficient c at location
// (l1, l2, l3, l4) with weight w = M[i,k] * s, the fibres of the partial projections
//   P_j[r at mode j, l_m at the other modes],  P_j = X x_m U_m^T for every m != j,
// times w, written to out[(t * tau + c) * sum_n + off_j + r]. The fibres come from
//   B34 = X x3 U3^T x4 U4^T (modes 1, 2 missing one more product; m1 m2 a3 a4 floats a tensor) and
//   A12 = X x1 U1^T x2 U2^T (modes 3, 4; m1 m2 R3 R4 floats a tensor); pair t reads tensor pair[2t].
// Both dictionary kinds in the ModeDims view (engine kernels.hpp): separable R3 = a3 = nL,
// R4 = a4 = nV; joint angular (spec 6.9) R3 = nL nV, a3 = r, R4 = a4 = 1 (U4 = 1), B34 is
// X x3 J^T, and the training backend asks for modes 1 and 2 only (sum_n = m1 + m2): P_3 is the A12
// row itself, reduced by train_z3.comp, and mode 4 has no Z.
BTFZ_STRUCT(TrainZParams) {
    BTFZ_UINT m1;
    BTFZ_UINT m2;
    BTFZ_UINT R3;          // rows of modes 3 and 4 (fibre lengths of P_3, P_4)
    BTFZ_UINT R4;
    BTFZ_UINT a3;          // atoms of mode 3 (decoding a location; mode 4's atoms = R4)
    BTFZ_UINT tau;
    BTFZ_UINT pairs;
    BTFZ_UINT Na;          // floats per A12 tensor (m1 m2 R3 R4)
    BTFZ_UINT Nb;          // floats per B34 tensor (m1 m2 a3 R4)
    BTFZ_UINT sum_n;       // m1 + m2 + R3 + R4 (separable), m1 + m2 (joint)
    BTFZ_UINT u_off1;      // offsets of modes 1..3 in the dictionary buffer (mode 0 at 0), floats
    BTFZ_UINT u_off2;
    BTFZ_UINT u_off3;
    BTFZ_UINT pad0;
    BTFZ_UINT pad1;
    BTFZ_UINT pad2;
};

// train_z3.comp: the joint kind's mode-3 Z (spec 6.9; P_3 = A12 since mode 4 is the identity)
// reduced on the device: Z3(k)[row, l3] = sum over the batch's kept coefficients c of dictionary k
// at atom l3 of w_c A12_t(c)[l1, l2, row]. Group g = k a3 + l3 (group_first + gl_GlobalInvocationID.y)
// sums its entries off[g] .. off[g+1]-1 (host-built lists, pair then coefficient order) in that
// order in float: out[(g - group_first) * R3 + row]. No atomics: the result does not depend on
// scheduling, and the host adds it into Z in double.
BTFZ_STRUCT(TrainZ3Params) {
    BTFZ_UINT R3;          // nL nV
    BTFZ_UINT s12;         // m1 m2: the stride of the pair index in A12
    BTFZ_UINT group_first;
    BTFZ_UINT groups;
};

#ifdef __cplusplus
}  // namespace btfz::gpu
#endif
#endif
