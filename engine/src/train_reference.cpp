// Plain C++ reference of one Algorithm 1 pass over a batch (lines 9-16), in double, written for
// clarity: the yardstick for the Vulkan backend at tiny sizes.
#include <cmath>

#include "btfz/engine/train.hpp"
#include "reference_math.hpp"
#include "train_common.hpp"

namespace btfz::engine {

namespace {

class ReferenceTrainBackend final : public TrainBackend {
public:
    ReferenceTrainBackend() : kernels_(make_reference_kernels()) {}
    std::string name() const override { return "cpu-reference"; }

    void set_ensemble(const Ensemble& e) override {
        e_ = e;
        kernels_->set_ensemble(e);
    }

    void accumulate(const float* X, uint32_t count, const TrainParams& prm, double beta,
                    TrainAccum& acc) override {
        const Shape& s = e_.shape;
        const uint64_t N = s.size();
        const uint32_t K = e_.K;
        // Lines 9-11: projection, keep tau largest |s|, error (Parseval: orthonormal U).
        std::vector<PointCode> codes(count);
        kernels_->encode(X, count, training_encode_params(prm), codes.data());
        std::vector<double> e, M(K), x(N), P(N), tmp(N);
        const double factor = membership_error_factor(prm, s);
        for (uint32_t p = 0; p < count; ++p) {
            point_errors(codes[p], N, e);
            soft_memberships(e, beta, factor, M.data(), acc);  // line 15
            for (uint64_t i = 0; i < N; ++i) x[i] = X[p * N + i];
            for (uint32_t k = 0; k < K; ++k) {
                if (M[k] < prm.weight_floor) continue;
                acc.pairs += 1;
                const auto& loc = codes[p].all_locations[k];
                const auto& val = codes[p].all_values[k];
                const ModeDims d = mode_dims(e_);
                for (int j = 0; j < 4; ++j) {
                    if (e_.joint() && j == 3) continue;  // the joint kind's identity mode 4 has no Z
                    // P_j = X projected on every mode except j (X x_m U_m^T, m != j): the mode-j
                    // unfolding of P_j is X_(j) (U4 x ... without j ... x U1) of line 16. Modes m != j
                    // end in atom space, mode j stays at its rows (ModeDims; both kinds).
                    std::vector<double> cur = x;
                    uint64_t dims[4];
                    for (int m = 0; m < 4; ++m) dims[m] = d.rows[m];
                    for (int m = 0; m < 4; ++m) {
                        if (m == j) continue;
                        uint64_t A = 1, B = 1;
                        for (int q = 0; q < m; ++q) A *= dims[q];
                        for (int q = m + 1; q < 4; ++q) B *= dims[q];
                        ref_mode_product(cur.data(), tmp.data(), A, dims[m], d.atoms[m], B, mode_matrix(e_, m, k),
                                         false);
                        cur.swap(tmp);
                        dims[m] = d.atoms[m];
                    }
                    // Z(j,k) += M_ik P_j(j) S_(j)^T, S with tau nonzeros: Z[r, l_j] += M s P_j[r, l_others].
                    const uint64_t nj = d.rows[j], cj = d.atoms[j];
                    uint64_t stride = 1;  // of mode j, in core locations and in P_j alike (modes < j: atoms)
                    for (int m = 0; m < j; ++m) stride *= d.atoms[m];
                    double* Z = acc.Z[j].data() + uint64_t(k) * nj * cj;
                    for (size_t c = 0; c < loc.size(); ++c) {
                        const uint64_t lj = (loc[c] / stride) % cj;
                        const uint64_t low = loc[c] % stride, high = loc[c] / (stride * cj);
                        const uint64_t base = low + stride * nj * high;
                        const double w = M[k] * val[c];
                        for (uint64_t r = 0; r < nj; ++r) Z[lj * nj + r] += w * cur[base + r * stride];
                    }
                }
            }
        }
    }

private:
    std::unique_ptr<Kernels> kernels_;
    Ensemble e_;
};

}  // namespace

std::unique_ptr<TrainBackend> make_reference_train_backend() {
    return std::make_unique<ReferenceTrainBackend>();
}

}  // namespace btfz::engine
