// Measurements behind `btfz bench`: the device's matrix-product ceiling and kernel throughput,
// taken in the same process so ratios compare like with like.
#pragma once

#include <cstdint>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"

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

// Seconds per training point per iteration of a TrainBackend (Algorithm 1 lines 9-16) on `points`
// random points: with soft memberships (beta ~ 0, every pair contributes: the first rounds) and
// binary ones (beta huge: one pair per point, the last rounds). The nominal FLOPs are those of the
// fused path (train_vulkan.cpp): per dictionary 2 N (sum_n + m1 + m2), per contributing pair
// 2 tau (2 m1 m2 + 2 nL nV); selection and Z sums not counted.
struct TrainBench {
    double soft_seconds = 0, binary_seconds = 0;
    double soft_flops = 0, binary_flops = 0;
};
TrainBench bench_train(TrainBackend& be, const Shape& s, const TrainParams& p, uint32_t points);

}  // namespace btfz::engine
