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
// R4 = a4 = nV; joint angular (spec 6.9) R3 = nL nV, a3 = r, R4 = a4 = 1 (U4 = 1) and no mode-4
// fibre (sum_n = m1 + m2 + R3), so P_3 is the A12 row itself and B34 is X x3 J^T.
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
    BTFZ_UINT sum_n;       // m1 + m2 + R3 (+ R4 when separable)
    BTFZ_UINT u_off1;      // offsets of modes 1..3 in the dictionary buffer (mode 0 at 0), floats
    BTFZ_UINT u_off2;
    BTFZ_UINT u_off3;
    BTFZ_UINT pad0;
    BTFZ_UINT pad1;
    BTFZ_UINT pad2;
};

#ifdef __cplusplus
}  // namespace btfz::gpu
#endif
#endif
