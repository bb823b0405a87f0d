// Benchmarks of the engine kernels against the device's own matrix-product ceiling.
#include "btfz/engine/bench.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "btfz/engine/ensemble.hpp"
#include "btfz_shared.h"

namespace btfz::engine {

namespace {
double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

double gemm_gflops(Context& ctx) {
    double best = 0;
    for (uint32_t n : {256u, 512u, 1024u}) {
        const uint32_t M = n, N = n, K = n, N4 = n;
        std::vector<float> A(uint64_t(M) * K), B(uint64_t(K) * N4);
        Rng rng(n);
        for (auto& v : A) v = float(rng.uniform() - 0.5);
        for (auto& v : B) v = float(rng.uniform() - 0.5);
        Buffer a(ctx, A.size() * 4), b(ctx, B.size() * 4), c(ctx, uint64_t(M) * N * 4);
        a.upload(A.data(), A.size() * 4);
        b.upload(B.data(), B.size() * 4);
        gpu::GemmParams p{M, N, K, N4};
        const int reps = n <= 256 ? 8 : (n <= 512 ? 3 : 1);
        // Two workgroup shapes of the same 4 x 4 register tile; the best of both is the ceiling.
        for (int variant = 0; variant < 2; ++variant) {
            const Pipeline& pl = variant == 0 ? ctx.pipeline("gemm", 3, sizeof(gpu::GemmParams))
                                              : ctx.pipeline("gemm_tiled", 3, sizeof(gpu::GemmParams));
            const uint32_t gx = variant == 0 ? (M / 4 + 63) / 64 : (M / 4 + 15) / 16;
            const uint32_t gy = variant == 0 ? N / 4 : (N / 4 + 3) / 4;
            auto run = [&](int r) {
                Context::Recorder rec(ctx);
                for (int i = 0; i < r; ++i) {
                    rec.dispatch(pl, {{&a}, {&b}, {&c}}, &p, gx, gy);
                    rec.barrier();
                }
                rec.submit_and_wait();
            };
            run(1);  // warm-up (pipeline compile, page faults)
            const double t0 = now();
            run(reps);
            const double dt = (now() - t0) / reps;
            best = std::max(best, 2.0 * M * N * K / dt * 1e-9);
        }
        // Spot check a few entries of C so a broken shader cannot report a fast time.
        std::vector<float> C(uint64_t(M) * N);
        c.download(C.data(), C.size() * 4);
        for (uint32_t t = 0; t < 8; ++t) {
            const uint32_t i = uint32_t(rng.next() % M), j = uint32_t(rng.next() % N);
            double ref = 0;
            for (uint32_t k = 0; k < K; ++k) ref += double(A[i + uint64_t(M) * k]) * B[uint64_t(k) * N4 + j];
            if (std::fabs(ref - C[i + uint64_t(M) * j]) > 1e-3 * std::sqrt(double(K)))
                throw VulkanError("gemm benchmark: wrong product at (" + std::to_string(i) + ", " +
                                  std::to_string(j) + ")");
        }
    }
    return best;
}

ProjectionBench bench_projection(Kernels& k, const Shape& s, uint32_t K, uint32_t points, int repeats) {
    const Ensemble e = random_orthonormal_ensemble(K, s, 1);
    k.set_ensemble(e);
    std::vector<float> X(s.size() * points);
    Rng rng(2);
    for (auto& v : X) v = float(rng.normal());
    std::vector<float> S(s.size() * points * K);
    k.project(X.data(), std::min<uint32_t>(points, 1), S.data());  // warm-up
    double best = 1e30;
    for (int r = 0; r < repeats; ++r) {
        const double t0 = now();
        k.project(X.data(), points, S.data());
        best = std::min(best, now() - t0);
    }
    ProjectionBench b;
    b.seconds = best;
    const double flops = 2.0 * double(s.size()) * (s.m1 + s.m2 + s.nL + s.nV) * K * points;
    b.gflops = flops / best * 1e-9;
    return b;
}

double bench_encode(Kernels& k, const Shape& s, uint32_t K, uint32_t points, const EncodeParams& p, int repeats) {
    const Ensemble e = random_orthonormal_ensemble(K, s, 3);
    k.set_ensemble(e);
    std::vector<float> X(s.size() * points);
    Rng rng(4);
    for (auto& v : X) v = float(rng.normal());
    std::vector<PointCode> out(points);
    double best = 1e30;
    for (int r = 0; r < repeats; ++r) {
        const double t0 = now();
        k.encode(X.data(), points, p, out.data());
        best = std::min(best, now() - t0);
    }
    return points / best;
}

TrainBench bench_train(TrainBackend& be, const Shape& s, const TrainParams& prm, uint32_t P) {
    TrainParams p = prm;
    p.batch = P;
    const Ensemble e = random_orthonormal_ensemble(p.K, s, 1);
    be.set_ensemble(e);
    const uint64_t N = s.size();
    std::vector<float> X(uint64_t(P) * N);
    Rng rng(3);
    for (auto& v : X) v = float(rng.normal());
    auto time_it = [&](double beta) {
        TrainAccum acc;
        acc.reset(e);
        const double t0 = now();
        be.accumulate(X.data(), P, p, beta, acc);
        return (now() - t0) / P;
    };
    time_it(1e-30);  // warm-up: pipelines, buffers
    TrainBench b;
    b.soft_seconds = time_it(1e-30);
    b.binary_seconds = time_it(1e30);
    const double sum_n = double(s.m1) + s.m2 + s.nL + s.nV;
    const double per_dict = 2.0 * N * (sum_n + s.m1 + s.m2);
    const double fib = 2.0 * p.tau * (2.0 * s.m1 * s.m2 + 2.0 * double(s.nL) * s.nV);
    b.soft_flops = p.K * (per_dict + fib);
    b.binary_flops = p.K * per_dict + fib;
    return b;
}

}  // namespace btfz::engine
