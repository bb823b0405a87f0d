// Struct layouts shared by C++ (engine/) and GLSL (shaders/): written once, included by both.
// In C++ the types map to <cstdint>; in GLSL to the scalar/vector types of the same size.
// Every push-constant block is std430-compatible: 4-byte scalars only, no vec3.
#ifndef BTFZ_SHARED_H
#define BTFZ_SHARED_H

#ifdef __cplusplus
#include <cstdint>
#define BTFZ_UINT uint32_t
#define BTFZ_FLOAT float
#define BTFZ_STRUCT(name) struct name
#else
#define BTFZ_UINT uint
#define BTFZ_FLOAT float
#define BTFZ_STRUCT(name) struct name
#endif

#ifdef __cplusplus
namespace btfz::gpu {
#endif

// mode_product.comp: out[t][a + A*(i + m*b)] = sum_j in[map_in[t]][a + A*(j + n*b)] * M[map_mat[t]](j, i)
// for i < m, j < n: the mode has length n in the input and m in the output (n = m for the separable
// kind; the joint kind's (nL nV) x r mode has n != m, spec 6.9). M is stored row-padded:
// M(j, i) = mat[mat_index * n * m4 + j * m4 + i], m4 = m rounded up to 4.
BTFZ_STRUCT(ModeProductParams) {
    BTFZ_UINT A;
    BTFZ_UINT n;           // input length of the mode (the j of the sum)
    BTFZ_UINT B;
    BTFZ_UINT n4;          // output length m rounded up to 4 (row pitch of M)
    BTFZ_UINT in_stride;   // floats between input tensors
    BTFZ_UINT out_stride;  // floats between output tensors
    BTFZ_UINT count;       // output tensors in this dispatch
    BTFZ_UINT vec4_path;   // 1 when A % 4 == 0 (four consecutive a share j and b)
    BTFZ_UINT m;           // output length of the mode (the i of the result)
    // one_mat = 1: `mat` holds dictionary mat_first's matrix alone and only the tensors t with
    // map_mat[t] == mat_first are computed (the K matrices together exceed one binding).
    BTFZ_UINT one_mat;
    BTFZ_UINT mat_first;
    BTFZ_UINT pad0;
};

// gemm.comp: C[m + M*c] = sum_k A[m + M*k] * B[k*N4 + c]  (A column-major, B row-major padded)
BTFZ_STRUCT(GemmParams) {
    BTFZ_UINT M;
    BTFZ_UINT N;
    BTFZ_UINT K;
    BTFZ_UINT N4;
};

// Selection state of one segment (one data point projected on one dictionary).
BTFZ_STRUCT(SelectState) {
    BTFZ_UINT prefix;      // decided high bits of the key for the current stage
    BTFZ_UINT remaining;   // elements still to pick among those matching the prefix
    BTFZ_UINT t_abs;       // threshold |s| bits (after pass 2)
    BTFZ_UINT t_idx;       // threshold inverted index (after pass 4; 0 when no tie-break needed)
    BTFZ_UINT need_ties;   // 1 when the threshold |s| is shared by more elements than needed
    BTFZ_UINT counter;     // compaction slot counter
    BTFZ_UINT pad0;
    BTFZ_UINT pad1;
};

BTFZ_STRUCT(SelectParams) {
    BTFZ_UINT N;           // elements per segment (core size C)
    BTFZ_UINT segments;
    BTFZ_UINT tau;
    BTFZ_UINT pass;        // histogram pass 0..4
};

// Result of the error/early-stopping decision of one segment.
BTFZ_STRUCT(DecideResult) {
    BTFZ_UINT count;       // coefficients kept
    BTFZ_UINT reached;     // error <= epsilon
    BTFZ_FLOAT err_hi;     // error (sum of squares) as a float-float pair
    BTFZ_FLOAT err_lo;
};

BTFZ_STRUCT(DecideParams) {
    BTFZ_UINT segments;
    BTFZ_UINT tau;
    BTFZ_UINT K;               // dictionaries per data point in this dispatch
    BTFZ_UINT early_stop;
    BTFZ_FLOAT threshold_hi;   // epsilon * N as float-float
    BTFZ_FLOAT threshold_lo;
    BTFZ_UINT gram;            // 1: Gram error model
    // Atoms of modes 1-4 (ModeDims::atoms, the Gram matrices' sizes): m1, m2, nL, nV separable;
    // m1, m2, r, 1 joint angular.
    BTFZ_UINT m1;
    BTFZ_UINT m2;
    BTFZ_UINT nL;
    BTFZ_UINT nV;
    BTFZ_UINT k_offset;        // first dictionary of this dispatch (groups when K does not fit)
    BTFZ_UINT k_total;         // dictionaries in the ensemble (layout of the Gram buffer)
    BTFZ_UINT pad0;
};

#define BTFZ_HIST_BINS 4096u
#define BTFZ_HIST_ITEMS 16u    // elements per invocation in histogram/compaction passes

#ifdef __cplusplus
}  // namespace btfz::gpu
#endif

#ifdef __cplusplus
namespace btfz::gpu {
#endif
// decode.comp: one texel query (sampled indices l, v or unit directions).
BTFZ_STRUCT(DecodeQuery) {
    BTFZ_UINT x;
    BTFZ_UINT y;
    BTFZ_UINT l;
    BTFZ_UINT v;
    BTFZ_FLOAT lx;
    BTFZ_FLOAT ly;
    BTFZ_FLOAT lz;
    BTFZ_FLOAT vx;
    BTFZ_FLOAT vy;
    BTFZ_FLOAT vz;
    BTFZ_UINT pad0;
    BTFZ_UINT pad1;
};
BTFZ_STRUCT(DecodeParams) {
    BTFZ_UINT count;
    BTFZ_UINT mode;
    BTFZ_UINT pad0;
    BTFZ_UINT pad1;
};
#ifdef __cplusplus
}  // namespace btfz::gpu
#endif

#endif  // BTFZ_SHARED_H
