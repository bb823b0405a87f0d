// Building blocks of the native CPU backend (native_kernels.cpp, native_train.cpp): a parallel
// loop, BLAS mode products over one data point, and the top-tau selection with its error sums.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "btfz/engine/kernels.hpp"
#include "btfz/model.hpp"

namespace btfz::engine::native {

// Runs f(task, worker) for task in [0, n) on up to `threads` threads (worker < threads); tasks are
// handed out in order from a shared counter. The first exception is rethrown after all threads end.
void parallel_for(uint32_t n, uint32_t threads, const std::function<void(uint32_t task, uint32_t worker)>& f);

// Sets the BLAS library's own thread count (the backend calls BLAS from its workers with 1).
void set_blas_threads(int n);

// An ensemble prepared for the mode products. Modes 1 and 2 (m1, m2) are applied as one product
// with the Kronecker matrix U2 (x) U1 when m1 m2 <= 256: one well-shaped GEMM instead of two
// thin ones (more flops, but at BLAS speed).
struct Prepared {
    Ensemble e;
    ModeDims d;                              // mode_dims(e): rows and atoms per mode (both kinds)
    bool fused12 = false;
    std::vector<float> kron;                 // per k: (m1 m2)^2, kron[k][X + M*Y] = U1[x1,y1] U2[x2,y2]
    std::array<std::vector<double>, 4> gram; // gram_matrices(e), for the Gram error model
    void set(const Ensemble& ens, bool with_gram);
};

enum : uint32_t { kMode1 = 1, kMode2 = 2, kMode3 = 4, kMode4 = 8, kAllModes = 15 };

// out = in x_j U(j,k)^T for the modes in `modes` (projection) or x_j U(j,k) (inverse: reconstruction),
// with rectangular modes (ModeDims: the joint kind's mode 3 is (nL nV) x r, its mode 4 the identity).
// in_atoms: the modes of `in` already in atom (core) space; kAuto = none for a projection, all for
// a reconstruction. tmp: scratch of 2 N floats (N = shape.size() >= every intermediate size).
// in, out and tmp must not overlap.
constexpr uint32_t kAuto = ~0u;
void transform(const Prepared& p, uint32_t k, const float* in, float* out, float* tmp, uint32_t modes, bool inverse,
               uint32_t in_atoms = kAuto);

// Reusable buffers of select_top.
struct SelectScratch {
    std::vector<uint32_t> hist;
    std::vector<uint64_t> keys;
};
// The tau locations of largest |S| in decreasing |S|, equal |S| by lower location first (the rule
// of the reference and the Vulkan path), exactly.
void select_top(const float* S, uint64_t N, uint32_t tau, SelectScratch& scratch, std::vector<uint32_t>& order);

// Algorithm 2's error walk over one dictionary's ordered selection: starting from norm2 = ||X||^2,
// adds each coefficient's error change (energy or Gram model), stopping early as prm says.
// order/values hold the tau candidates; returns the kept count, sets err (squared, not per element)
// and reached.
uint32_t error_walk(const Prepared& p, uint32_t k, const std::vector<uint32_t>& order, const float* S,
                    double norm2, const EncodeParams& prm, double& err, bool& reached);

}  // namespace btfz::engine::native
