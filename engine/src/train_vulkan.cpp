// Vulkan backend of Algorithm 1's per-batch work (lines 9-16).
//  - Lines 9-11 (projection, top-tau selection, errors e_ik) are the engine's Algorithm 2 kernels
//    with early stopping off and every dictionary's selection kept (Kernels::encode, keep_all).
//  - Line 15 (memberships) is K exponentials per point on the host (train_common.cpp): it is
//    negligible beside the N-sized work, and it needs the errors the host already has.
//  - Line 16 (Z accumulation) on the device: per (point, dictionary) pair with M above the weight
//    floor, two mode products give A12 = X x1 U1^T x2 U2^T and two more B34 = X x3 U3^T x4 U4^T
//    (the engine's mode_product shader, the same cost as one projection), then train_z.comp
//    contracts one more mode for just the tau fibres each P_j needs (tau * sum_j n_j outputs,
//    tau * (2 m1 m2 + 2 nL nV) MACs). The host adds those few values into Z in double.
// Pairs are processed in chunks whose N-float tensors fit one storage binding (128 MiB on lavapipe).
#include <algorithm>
#include <cmath>

#include "btfz/engine/context.hpp"
#include "btfz/engine/train.hpp"
#include "train_common.hpp"
#include "train_shared.h"  // includes btfz_shared.h (ModeProductParams), which has no guard

namespace btfz::engine {

namespace {

uint32_t div_up(uint64_t a, uint64_t b) { return uint32_t((a + b - 1) / b); }

class VulkanTrainBackend final : public TrainBackend {
public:
    explicit VulkanTrainBackend(Context& ctx) : ctx_(ctx), kernels_(make_vulkan_kernels(ctx)) {}
    std::string name() const override { return "vulkan:" + ctx_.info().name; }

    void set_ensemble(const Ensemble& e) override {
        e_ = e;
        kernels_->set_ensemble(e);
        // Matrices for mode_product (projection): row-padded M(j=r, i=c) = U[r, c].
        std::vector<float> flat;
        for (int j = 0; j < 4; ++j) {
            const uint32_t n = e.shape.dim(j), n4 = (n + 3) / 4 * 4;
            std::vector<float> proj(uint64_t(e.K) * n * n4, 0.f);
            for (uint32_t k = 0; k < e.K; ++k)
                for (uint32_t r = 0; r < n; ++r)
                    for (uint32_t c = 0; c < n; ++c) proj[(uint64_t(k) * n + r) * n4 + c] = e.at(j, k, r, c);
            mats_[j] = Buffer(ctx_, proj.size() * 4);
            mats_[j].upload(proj.data(), proj.size() * 4);
            u_off_[j] = uint32_t(flat.size());
            flat.insert(flat.end(), e.mode[j].begin(), e.mode[j].end());
        }
        dict_ = Buffer(ctx_, flat.size() * 4);
        dict_.upload(flat.data(), flat.size() * 4);
    }

    void accumulate(const float* X, uint32_t count, const TrainParams& prm, double beta,
                    TrainAccum& acc) override {
        const Shape& s = e_.shape;
        const uint64_t N = s.size();
        const uint32_t K = e_.K;
        std::vector<PointCode> codes(count);
        kernels_->encode(X, count, training_encode_params(prm), codes.data());  // lines 9-11
        std::vector<double> e, M(uint64_t(count) * K);
        for (uint32_t p = 0; p < count; ++p) {
            point_errors(codes[p], N, e);
            soft_memberships(e, beta, M.data() + uint64_t(p) * K, acc);  // line 15
        }
        // Pairs contributing to Z, in (point, dictionary) order (the reference's order).
        std::vector<std::pair<uint32_t, uint32_t>> pairs;
        for (uint32_t p = 0; p < count; ++p)
            for (uint32_t k = 0; k < K; ++k)
                if (M[uint64_t(p) * K + k] >= prm.weight_floor) pairs.push_back({p, k});
        acc.pairs += pairs.size();
        const uint64_t range = std::min<uint64_t>(ctx_.info().max_storage_buffer_range, 1ull << 31);
        const uint64_t budget = std::min<uint64_t>(range, std::max<uint64_t>(ctx_.info().heap_bytes / 16, N * 4));
        const uint32_t per = uint32_t(std::max<uint64_t>(1, budget / (N * 4)));
        const uint32_t tau = prm.tau;
        const uint32_t sum_n = s.m1 + s.m2 + s.nL + s.nV;
        std::vector<float> fib;
        for (size_t t0 = 0; t0 < pairs.size(); t0 += per) {
            const uint32_t T = uint32_t(std::min<size_t>(per, pairs.size() - t0));
            const uint32_t p_first = pairs[t0].first, p_last = pairs[t0 + T - 1].first;
            const uint32_t P = p_last - p_first + 1;
            ensure(input_, uint64_t(P) * N * 4);
            input_.upload(X + uint64_t(p_first) * N, uint64_t(P) * N * 4);
            std::vector<uint32_t> map(2 * T), map2(2 * T), dk(T), loc(uint64_t(T) * tau);
            std::vector<float> w(uint64_t(T) * tau);
            for (uint32_t t = 0; t < T; ++t) {
                const auto [p, k] = pairs[t0 + t];
                map[2 * t] = p - p_first;
                map[2 * t + 1] = k;
                map2[2 * t] = t;
                map2[2 * t + 1] = k;
                dk[t] = k;
                const double m = M[uint64_t(p) * K + k];
                for (uint32_t c = 0; c < tau; ++c) {
                    loc[uint64_t(t) * tau + c] = codes[p].all_locations[k][c];
                    w[uint64_t(t) * tau + c] = float(m * codes[p].all_values[k][c]);
                }
            }
            ensure(map_, map.size() * 4);
            map_.upload(map.data(), map.size() * 4);
            ensure(map2_, map2.size() * 4);
            map2_.upload(map2.data(), map2.size() * 4);
            ensure(pair_, dk.size() * 4);
            pair_.upload(dk.data(), dk.size() * 4);
            ensure(loc_, loc.size() * 4);
            loc_.upload(loc.data(), loc.size() * 4);
            ensure(w_, w.size() * 4);
            w_.upload(w.data(), w.size() * 4);
            const uint64_t fib_count = uint64_t(T) * tau * sum_n;
            ensure(out_, fib_count * 4);
            ensure(tmp_, uint64_t(T) * N * 4);
            ensure(a12_, uint64_t(T) * N * 4);
            ensure(b34_, uint64_t(T) * N * 4);

            Context::Recorder rec(ctx_);
            // A12 = (X x1 U1^T) x2 U2^T ; B34 = (X x3 U3^T) x4 U4^T.
            mode_product(rec, input_, P, map_, tmp_, 0, T);
            mode_product(rec, input_, P, map_, b34_, 2, T);  // b34_ holds X x3 U3^T for now
            rec.barrier();
            mode_product(rec, tmp_, T, map2_, a12_, 1, T);
            rec.barrier();
            mode_product(rec, b34_, T, map2_, tmp_, 3, T);  // tmp_ = B34
            rec.barrier();
            gpu::TrainZParams zp{};
            zp.m1 = s.m1;
            zp.m2 = s.m2;
            zp.nL = s.nL;
            zp.nV = s.nV;
            zp.tau = tau;
            zp.pairs = T;
            zp.N = uint32_t(N);
            zp.sum_n = sum_n;
            zp.u_off1 = u_off_[1];
            zp.u_off2 = u_off_[2];
            zp.u_off3 = u_off_[3];
            const Pipeline& pl = ctx_.pipeline("train_z", 7, sizeof(gpu::TrainZParams));
            rec.dispatch(pl,
                         {{&a12_, 0, uint64_t(T) * N * 4},
                          {&tmp_, 0, uint64_t(T) * N * 4},
                          {&dict_},
                          {&loc_, 0, loc.size() * 4},
                          {&w_, 0, w.size() * 4},
                          {&pair_, 0, dk.size() * 4},
                          {&out_, 0, fib_count * 4}},
                         &zp, div_up(uint64_t(tau) * sum_n, 64), T);
            rec.submit_and_wait();
            fib.resize(fib_count);
            out_.download(fib.data(), fib_count * 4);
            // Z(j,k)[r, l_j] += fibre (double, pair order = the reference's order).
            for (uint32_t t = 0; t < T; ++t) {
                const uint32_t k = dk[t];
                for (uint32_t c = 0; c < tau; ++c) {
                    const uint32_t L = loc[uint64_t(t) * tau + c];
                    const uint32_t l[4] = {L % s.m1, (L / s.m1) % s.m2, (L / (s.m1 * s.m2)) % s.nL,
                                           L / (s.m1 * s.m2 * s.nL)};
                    const float* f = fib.data() + (uint64_t(t) * tau + c) * sum_n;
                    for (int j = 0; j < 4; ++j) {
                        const uint32_t n = s.dim(j);
                        double* Z = acc.Z[j].data() + (uint64_t(k) * n + l[j]) * n;
                        for (uint32_t r = 0; r < n; ++r) Z[r] += f[r];
                        f += n;
                    }
                }
            }
        }
    }

private:
    void ensure(Buffer& b, uint64_t bytes) {
        if (b.size() < bytes) b = Buffer(ctx_, std::max<uint64_t>(bytes, 16));
    }

    // dst[t] = src[map[2t]] x_j U(j, map[2t+1])^T for t < T (mode_product.comp).
    void mode_product(Context::Recorder& rec, const Buffer& src, uint32_t src_tensors, const Buffer& map,
                      const Buffer& dst, int j, uint32_t T) {
        const Shape& s = e_.shape;
        const uint64_t N = s.size();
        uint64_t A = 1;
        for (int m = 0; m < j; ++m) A *= s.dim(m);
        const uint32_t n = s.dim(j);
        gpu::ModeProductParams p{};
        p.A = uint32_t(A);
        p.n = n;
        p.B = uint32_t(N / (A * n));
        p.n4 = (n + 3) / 4 * 4;
        p.in_stride = uint32_t(N);
        p.out_stride = uint32_t(N);
        p.count = T;
        p.vec4_path = (A % 4 == 0) ? 1u : 0u;
        const Pipeline& pl = ctx_.pipeline("mode_product", 4, sizeof(gpu::ModeProductParams));
        rec.dispatch(pl,
                     {{&src, 0, uint64_t(src_tensors) * N * 4},
                      {&dst, 0, uint64_t(T) * N * 4},
                      {&mats_[j]},
                      {&map, 0, uint64_t(T) * 8}},
                     &p, div_up(div_up(A * p.B, 4), 64), div_up(n, 4), T);
    }

    Context& ctx_;
    std::unique_ptr<Kernels> kernels_;
    Ensemble e_;
    Buffer mats_[4], dict_;
    uint32_t u_off_[4] = {0, 0, 0, 0};
    Buffer input_, tmp_, a12_, b34_, map_, map2_, pair_, loc_, w_, out_;
};

}  // namespace

std::unique_ptr<TrainBackend> make_vulkan_train_backend(Context& ctx) {
    return std::make_unique<VulkanTrainBackend>(ctx);
}

}  // namespace btfz::engine
