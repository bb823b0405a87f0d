// Native CPU backend of Algorithm 1's per-batch work (lines 9-16), the counterpart of
// train_vulkan.cpp's fused path:
//   B34 = X x3 U3^T x4 U4^T,  S = B34 x1 U1^T x2 U2^T (line 9),  A12 = X x1 U1^T x2 U2^T
// per (point, dictionary) through BLAS mode products; the tau largest |s| and the Parseval errors
// (lines 10-11); soft memberships on the errors (line 15, train_common.cpp); then line 16's
// Z(j,k) += M_ik P_j(j) S_(j)^T contracts one more mode for just the fibres each kept coefficient
// needs: P_1 = B34 x2, P_2 = B34 x1, P_3 = A12 x4, P_4 = A12 x3, in double.
// Phase 1 runs over (point, dictionary) tasks; phase 2 over dictionaries, each adding its points in
// point order, so the sums do not depend on the number of threads.
#include <algorithm>

#include "btfz/engine/native.hpp"
#include "native_math.hpp"
#include "train_common.hpp"

namespace btfz::engine {

namespace {

class NativeTrainBackend final : public TrainBackend {
public:
    explicit NativeTrainBackend(uint32_t threads) : threads_(threads ? threads : native_threads()) {
        native::set_blas_threads(1);
    }
    std::string name() const override { return native_description(threads_); }

    void set_ensemble(const Ensemble& e) override {
        check_ensemble(e);
        prep_.set(e, false);
    }

    void accumulate(const float* X, uint32_t count, const TrainParams& prm, double beta, TrainAccum& acc) override {
        const uint64_t N = prep_.e.shape.size();
        const uint32_t K = prep_.e.K;
        // Points per chunk: their K B34 and A12 tensors stay within about 1 GiB (at least one point).
        const uint64_t per_point = uint64_t(K) * N * 4 * 2;
        const uint32_t chunk = uint32_t(std::max<uint64_t>(1, (1ull << 30) / per_point));
        for (uint32_t p0 = 0; p0 < count; p0 += chunk)
            run(X + uint64_t(p0) * N, std::min(chunk, count - p0), prm, beta, acc);
    }

private:
    void run(const float* X, uint32_t P, const TrainParams& prm, double beta, TrainAccum& acc) {
        const Shape& s = prep_.e.shape;
        const uint64_t N = s.size(), C = prep_.e.core_size();
        const uint32_t K = prep_.e.K, T = P * K;
        const EncodeParams ep = training_encode_params(prm);
        if (b34_.size() < uint64_t(T) * N) {
            b34_.resize(uint64_t(T) * N);
            a12_.resize(uint64_t(T) * N);
        }
        if (tmp_.size() != threads_) {
            tmp_.assign(threads_, {});
            sbuf_.assign(threads_, {});
            sel_.assign(threads_, {});
        }
        std::vector<double> norm2(P);
        for (uint32_t p = 0; p < P; ++p) {
            double v = 0;
            for (uint64_t i = 0; i < N; ++i) v += double(X[p * N + i]) * X[p * N + i];
            norm2[p] = v;
        }
        std::vector<std::vector<uint32_t>> loc(T);
        std::vector<std::vector<float>> val(T);
        std::vector<double> err(T);
        native::parallel_for(T, threads_, [&](uint32_t t, uint32_t w) {
            const uint32_t p = t / K, k = t % K;
            // Sized separately: the core C differs by kind (m1 m2 r joint, N separable), and one
            // backend trains the channels of a mixed-kind ensemble one after the other (spec 6.9).
            if (tmp_[w].size() < 2 * N) tmp_[w].resize(2 * N);
            if (sbuf_[w].size() < C) sbuf_[w].resize(C);
            const float* x = X + uint64_t(p) * N;
            float* b34 = b34_.data() + uint64_t(t) * N;
            float* a12 = a12_.data() + uint64_t(t) * N;
            float* S = sbuf_[w].data();
            native::transform(prep_, k, x, b34, tmp_[w].data(), native::kMode3 | native::kMode4, false);
            native::transform(prep_, k, b34, S, tmp_[w].data(), native::kMode1 | native::kMode2, false,
                              native::kMode3 | native::kMode4);
            native::transform(prep_, k, x, a12, tmp_[w].data(), native::kMode1 | native::kMode2, false);
            native::select_top(S, C, ep.tau, sel_[w], loc[t]);
            bool reached;
            native::error_walk(prep_, k, loc[t], S, norm2[p], ep, err[t], reached);
            val[t].resize(ep.tau);
            for (uint32_t z = 0; z < ep.tau; ++z) val[t][z] = S[loc[t][z]];
        });
        // Line 15, point by point in order (as the other backends).
        std::vector<double> M(T), e(K);
        const double factor = membership_error_factor(prm, s);
        for (uint32_t p = 0; p < P; ++p) {
            for (uint32_t k = 0; k < K; ++k) e[k] = std::max(0.0, err[uint64_t(p) * K + k]);
            soft_memberships(e, beta, factor, M.data() + uint64_t(p) * K, acc);
        }
        // Line 16, one dictionary per task, its points in order.
        std::vector<uint64_t> pairs(K, 0);
        native::parallel_for(K, threads_, [&](uint32_t k, uint32_t) {
            for (uint32_t p = 0; p < P; ++p) {
                const uint64_t t = uint64_t(p) * K + k;
                if (M[t] < prm.weight_floor) continue;
                ++pairs[k];
                z_fibres(k, b34_.data() + t * N, a12_.data() + t * N, loc[t], val[t], M[t], acc);
            }
        });
        for (uint32_t k = 0; k < K; ++k) acc.pairs += pairs[k];
    }

    // Both kinds through the ModeDims view: for the joint kind mode 3 is the (nL nV) x r basis J (its
    // Z is (nL nV) x r, P_3 = A12 since mode 4 is the identity) and mode 4 has no Z.
    void z_fibres(uint32_t k, const float* b34, const float* a12, const std::vector<uint32_t>& loc,
                  const std::vector<float>& val, double m, TrainAccum& acc) const {
        const ModeDims& d = prep_.d;
        const uint32_t m1 = d.rows[0], m2 = d.rows[1], R3 = d.rows[2], R4 = d.rows[3], A3 = d.atoms[2];
        const uint64_t M12 = uint64_t(m1) * m2;
        const bool has4 = !prep_.e.joint();
        const float* U[4];
        for (int j = 0; j < 4; ++j) U[j] = mode_matrix(prep_.e, j, k);
        double* Z[4];
        for (int j = 0; j < 4; ++j)
            Z[j] = j == 3 && !has4 ? nullptr : acc.Z[j].data() + uint64_t(k) * d.rows[j] * d.atoms[j];
        std::vector<double> f(std::max(std::max(m1, m2), std::max(R3, R4)));
        for (size_t c = 0; c < loc.size(); ++c) {
            const uint32_t L = loc[c];
            const uint32_t l1 = L % m1, l2 = (L / m1) % m2;
            const double w = m * double(val[c]);
            const uint64_t o34 = M12 * (L / M12);  // offset of (., ., l3, l4) in B34 (atoms of modes 3, 4)
            // P_1[r, l2, l3, l4] = sum_j B34[r, j, l3, l4] U2[j, l2]
            std::fill(f.begin(), f.begin() + m1, 0.0);
            for (uint32_t j = 0; j < m2; ++j) {
                const double u = U[1][j + uint64_t(m2) * l2];
                const float* src = b34 + o34 + uint64_t(m1) * j;
                for (uint32_t r = 0; r < m1; ++r) f[r] += u * src[r];
            }
            for (uint32_t r = 0; r < m1; ++r) Z[0][uint64_t(l1) * m1 + r] += w * f[r];
            // P_2[l1, r, l3, l4] = sum_j U1[j, l1] B34[j, r, l3, l4]
            for (uint32_t r = 0; r < m2; ++r) {
                const float* src = b34 + o34 + uint64_t(m1) * r;
                double v = 0;
                for (uint32_t j = 0; j < m1; ++j) v += double(U[0][j + uint64_t(m1) * l1]) * src[j];
                Z[1][uint64_t(l2) * m2 + r] += w * v;
            }
        }
        // Modes 3 and 4 read the slice A12[l1, l2, ., .] (R3 x R4, stride m1 m2): gathered once per
        // (l1, l2) into a contiguous buffer, coefficients taken grouped by (l1, l2).
        std::vector<uint32_t> by12(loc.size());
        for (size_t c = 0; c < loc.size(); ++c) by12[c] = uint32_t(c);
        std::stable_sort(by12.begin(), by12.end(), [&](uint32_t a, uint32_t b) { return loc[a] % M12 < loc[b] % M12; });
        std::vector<float> slice(uint64_t(R3) * R4);
        uint64_t have = ~uint64_t(0);
        for (uint32_t c : by12) {
            const uint32_t L = loc[c];
            const uint64_t o12 = L % M12;
            const uint32_t l3 = uint32_t((L / M12) % A3), l4 = uint32_t(L / (M12 * A3));
            const double w = m * double(val[c]);
            if (o12 != have) {
                for (uint64_t q = 0; q < uint64_t(R3) * R4; ++q) slice[q] = a12[o12 + M12 * q];
                have = o12;
            }
            // P_3[l1, l2, r, l4] = sum_j A12[l1, l2, r, j] U4[j, l4]
            std::fill(f.begin(), f.begin() + R3, 0.0);
            for (uint32_t j = 0; j < R4; ++j) {
                const double u = U[3][j + uint64_t(R4) * l4];
                const float* src = slice.data() + uint64_t(R3) * j;
                for (uint32_t r = 0; r < R3; ++r) f[r] += u * src[r];
            }
            for (uint32_t r = 0; r < R3; ++r) Z[2][uint64_t(l3) * R3 + r] += w * f[r];
            if (!has4) continue;
            // P_4[l1, l2, l3, r] = sum_j A12[l1, l2, j, r] U3[j, l3]
            const float* u3 = U[2] + uint64_t(R3) * l3;
            for (uint32_t r = 0; r < R4; ++r) {
                const float* src = slice.data() + uint64_t(R3) * r;
                double v = 0;
                for (uint32_t j = 0; j < R3; ++j) v += double(u3[j]) * src[j];
                Z[3][uint64_t(l4) * R4 + r] += w * v;
            }
        }
    }

    uint32_t threads_;
    native::Prepared prep_;
    std::vector<float> b34_, a12_;
    std::vector<std::vector<float>> tmp_, sbuf_;
    std::vector<native::SelectScratch> sel_;
};

}  // namespace

std::unique_ptr<TrainBackend> make_native_train_backend(uint32_t threads) {
    return std::make_unique<NativeTrainBackend>(threads);
}

}  // namespace btfz::engine
