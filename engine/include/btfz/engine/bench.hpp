// Measurements behind `btfz bench`: the device's matrix-product ceiling and kernel throughput,
// taken in the same process so ratios compare like with like.
#pragma once

#include <cstdint>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"

namespace btfz::engine {

// Best GFLOP/s of the engine's GEMM shaders (gemm.comp, gemm_tiled.comp) over a few square sizes (2 M N K flops).
// Also checks one product against a host computation and throws if it is wrong.
double gemm_gflops(Context& ctx);

struct ProjectionBench {
    double seconds = 0;     // per call of Kernels::project on `points` points
    double gflops = 0;      // 2 N (m1 + m2 + nL + nV) per point and dictionary / seconds
};
ProjectionBench bench_projection(Kernels& k, const Shape& s, uint32_t K, uint32_t points, int repeats);

// Points per second of Kernels::encode (all K dictionaries, selection, membership).
double bench_encode(Kernels& k, const Shape& s, uint32_t K, uint32_t points, const EncodeParams& p,
                    int repeats);

}  // namespace btfz::engine
