// The native CPU backend: the engine's kernels (projection, reconstruction, Algorithm 2) and
// training backend (Algorithm 1, lines 9-16) in threaded C++ with the mode products in a BLAS
// (OpenBLAS through CBLAS). Same interfaces, same tie rules and membership rule as the Vulkan path
// and the plain reference; results do not depend on the number of threads.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"

namespace btfz::engine {

// Worker threads the native backend uses: $BTFZ_THREADS when set (1..256), else the number of
// hardware threads.
uint32_t native_threads();
// "native (OpenBLAS 0.3.21, 2 threads, <cpu>)": what `btfz devices` and the benchmarks print.
std::string native_description(uint32_t threads = 0);

// threads = 0: native_threads().
std::unique_ptr<Kernels> make_native_kernels(uint32_t threads = 0);
std::unique_ptr<TrainBackend> make_native_train_backend(uint32_t threads = 0);

// The machine's matrix-product ceiling: best float GFLOP/s of the BLAS sgemm (2 M N K flops) over a
// few square sizes on `threads` threads, checked against a direct computation (throws if wrong).
double native_gemm_gflops(uint32_t threads = 0);

}  // namespace btfz::engine
