// Native CPU implementation of the engine kernels: projection and reconstruction through BLAS mode
// products (native_math.cpp), Algorithm 2 (selection, error walk, membership) in threaded C++.
// Work is split into (data point, dictionary) tasks; each task's result depends only on its
// inputs, so any number of threads gives the same output.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <cblas.h>

#include "btfz/engine/native.hpp"
#include "native_math.hpp"

namespace btfz::engine {

uint32_t native_threads() {
    if (const char* env = std::getenv("BTFZ_THREADS")) {
        char* end = nullptr;
        const long v = std::strtol(env, &end, 10);
        if (end != env && *end == '\0' && v >= 1 && v <= 256) return uint32_t(v);
    }
    return std::max(1u, std::thread::hardware_concurrency());
}

namespace {

std::string cpu_model() {
    std::ifstream f("/proc/cpuinfo");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("model name", 0) == 0) {
            const size_t c = line.find(':');
            if (c != std::string::npos) return line.substr(line.find_first_not_of(" \t", c + 1));
        }
    return "CPU";
}

}  // namespace

std::string native_description(uint32_t threads) {
    if (threads == 0) threads = native_threads();
    // openblas_get_config(): "OpenBLAS 0.3.21 DYNAMIC_ARCH ..."; keep name and version, add the kernel.
    std::string cfg = openblas_get_config();
    const size_t sp = cfg.find(' ', cfg.find(' ') + 1);
    if (sp != std::string::npos) cfg = cfg.substr(0, sp);
    return "native (" + cfg + " " + openblas_get_corename() + ", " + std::to_string(threads) +
           (threads == 1 ? " thread, " : " threads, ") + cpu_model() + ")";
}

namespace {

struct TaskResult {
    std::vector<uint32_t> order;
    std::vector<float> values;
    uint32_t n = 0;
    double err = 0;
    bool reached = false;
};

class NativeKernels final : public Kernels {
public:
    explicit NativeKernels(uint32_t threads) : threads_(threads ? threads : native_threads()) {
        native::set_blas_threads(1);  // parallel over tasks, one BLAS thread each
    }
    std::string name() const override { return native_description(threads_); }

    void set_ensemble(const Ensemble& e) override {
        check_ensemble(e);
        prep_.set(e, true);
    }

    void project(const float* X, uint32_t count, float* S) override {
        const uint64_t N = prep_.e.shape.size(), C = prep_.e.core_size();
        const uint32_t K = prep_.e.K;
        scratch(N, C);
        native::parallel_for(count * K, threads_, [&](uint32_t t, uint32_t w) {
            const uint32_t p = t / K, k = t % K;
            native::transform(prep_, k, X + uint64_t(p) * N, S + uint64_t(t) * C, tmp_[w].data(), native::kAllModes,
                              false);
        });
    }

    void reconstruct(const float* S, const uint8_t* dict, uint32_t count, float* X) override {
        const uint64_t N = prep_.e.shape.size(), C = prep_.e.core_size();
        for (uint32_t p = 0; p < count; ++p)
            if (dict[p] >= prep_.e.K)
                throw std::invalid_argument("reconstruct: dictionary " + std::to_string(dict[p]) + " >= K");
        scratch(N, C);
        native::parallel_for(count, threads_, [&](uint32_t p, uint32_t w) {
            native::transform(prep_, dict[p], S + uint64_t(p) * C, X + uint64_t(p) * N, tmp_[w].data(),
                              native::kAllModes, true);
        });
    }

    void encode(const float* X, uint32_t count, const EncodeParams& prm, PointCode* out) override {
        const Ensemble& e = prep_.e;
        check_encode_params(e, prm);
        const uint64_t N = e.shape.size(), C = e.core_size();
        const uint32_t K = e.K;
        check_finite(X, N, count);
        std::vector<double> norm2(count);
        native::parallel_for(count, threads_, [&](uint32_t p, uint32_t) {
            double s = 0;
            const float* x = X + uint64_t(p) * N;
            for (uint64_t i = 0; i < N; ++i) s += double(x[i]) * x[i];
            norm2[p] = s;
        });
        scratch(N, C);
        std::vector<TaskResult> res(uint64_t(count) * K);
        native::parallel_for(count * K, threads_, [&](uint32_t t, uint32_t w) {
            const uint32_t p = t / K, k = t % K;
            float* S = s_[w].data();
            native::transform(prep_, k, X + uint64_t(p) * N, S, tmp_[w].data(), native::kAllModes, false);
            TaskResult& r = res[t];
            native::select_top(S, C, prm.tau, sel_[w], r.order);
            r.n = native::error_walk(prep_, k, r.order, S, norm2[p], prm, r.err, r.reached);
            r.order.resize(r.n);
            r.values.resize(r.n);
            for (uint32_t z = 0; z < r.n; ++z) r.values[z] = S[r.order[z]];
        });
        for (uint32_t p = 0; p < count; ++p) {
            PointCode& pc = out[p];
            pc = PointCode{};
            pc.dict_count.resize(K);
            pc.dict_error.resize(K);
            std::vector<uint8_t> reached(K);
            for (uint32_t k = 0; k < K; ++k) {
                const TaskResult& r = res[uint64_t(p) * K + k];
                pc.dict_count[k] = r.n;
                pc.dict_error[k] = r.err / double(N);
                reached[k] = r.reached;
            }
            const uint32_t a = choose_membership(pc.dict_count, pc.dict_error, reached);
            pc.membership = uint8_t(a);
            pc.reached = reached[a] != 0;
            pc.error = pc.dict_error[a];
            pc.locations = res[uint64_t(p) * K + a].order;
            pc.values = res[uint64_t(p) * K + a].values;
            if (prm.keep_all)
                for (uint32_t k = 0; k < K; ++k) {
                    pc.all_locations.push_back(std::move(res[uint64_t(p) * K + k].order));
                    pc.all_values.push_back(std::move(res[uint64_t(p) * K + k].values));
                }
        }
    }

private:
    void scratch(uint64_t N, uint64_t C) {
        if (tmp_.size() != threads_) {
            tmp_.resize(threads_);
            s_.resize(threads_);
            sel_.resize(threads_);
        }
        for (uint32_t w = 0; w < threads_; ++w) {
            if (tmp_[w].size() < 2 * N) tmp_[w].resize(2 * N);
            if (s_[w].size() < C) s_[w].resize(C);
        }
    }

    uint32_t threads_;
    native::Prepared prep_;
    std::vector<std::vector<float>> tmp_, s_;
    std::vector<native::SelectScratch> sel_;
};

}  // namespace

std::unique_ptr<Kernels> make_native_kernels(uint32_t threads) { return std::make_unique<NativeKernels>(threads); }

double native_gemm_gflops(uint32_t threads) {
    if (threads == 0) threads = native_threads();
    native::set_blas_threads(int(threads));
    double best = 0;
    for (int n : {512, 1024, 2048}) {
        std::vector<float> A(size_t(n) * n), B(size_t(n) * n), C(size_t(n) * n);
        for (size_t i = 0; i < A.size(); ++i) {
            A[i] = float((i * 7919) % 1000) / 1000.f - 0.5f;
            B[i] = float((i * 104729) % 997) / 997.f - 0.5f;
        }
        auto run = [&] {
            cblas_sgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, n, n, n, 1.f, A.data(), n, B.data(), n, 0.f,
                        C.data(), n);
        };
        run();  // warm-up (thread start, packing buffers)
        // Check a few entries against a direct double computation.
        for (int probe = 0; probe < 4; ++probe) {
            const int r = (probe * 131) % n, c = (probe * 257 + 3) % n;
            double ref = 0;
            for (int q = 0; q < n; ++q) ref += double(A[r + size_t(n) * q]) * B[q + size_t(n) * c];
            if (std::fabs(ref - C[r + size_t(n) * c]) > 1e-3 * std::sqrt(double(n)))
                throw std::runtime_error("BLAS sgemm check failed at n = " + std::to_string(n));
        }
        const int reps = n >= 2048 ? 2 : 6;
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < reps; ++i) run();
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / reps;
        best = std::max(best, 2.0 * n * n * double(n) / sec / 1e9);
    }
    native::set_blas_threads(1);
    return best;
}

}  // namespace btfz::engine
