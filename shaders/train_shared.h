// Struct layouts shared by the training backend (engine/src/train_vulkan.cpp) and its shaders.
#ifndef BTFZ_TRAIN_SHARED_H
#define BTFZ_TRAIN_SHARED_H

#include "btfz_shared.h"

#ifdef __cplusplus
namespace btfz::gpu {
#endif

// train_z.comp: for pair t (point, dictionary k = dict[t]) and kept coefficient c at location
// (l1, l2, l3, l4) with weight w = M[i,k] * s, the four fibres of the partial projections
//   P_j[r at mode j, l_m at the other modes],  P_j = X x_m U_m^T for every m != j,
// times w, written to out[(t * tau + c) * sum_n + off_j + r]. The fibres come from
//   B34 = X x3 U3^T x4 U4^T (modes 1, 2 missing one more product) and
//   A12 = X x1 U1^T x2 U2^T (modes 3, 4), N floats per tensor; pair t reads tensor pair[2t].
BTFZ_STRUCT(TrainZParams) {
    BTFZ_UINT m1;
    BTFZ_UINT m2;
    BTFZ_UINT nL;
    BTFZ_UINT nV;
    BTFZ_UINT tau;
    BTFZ_UINT pairs;
    BTFZ_UINT N;
    BTFZ_UINT sum_n;       // m1 + m2 + nL + nV
    BTFZ_UINT u_off1;      // offsets of modes 1..3 in the dictionary buffer (mode 0 at 0), floats
    BTFZ_UINT u_off2;
    BTFZ_UINT u_off3;
    BTFZ_UINT pad;
};

#ifdef __cplusplus
}  // namespace btfz::gpu
#endif
#endif
