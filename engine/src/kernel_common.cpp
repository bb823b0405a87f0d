// Parts shared by both kernel implementations: parameter checks, the membership rule, Gram matrices.
#include <algorithm>
#include <cmath>
#include <string>

#include "btfz/engine/kernels.hpp"
#include "btfz/layout.hpp"

#include <cblas.h>

namespace btfz::engine {

ModeDims mode_dims(const Ensemble& e) {
    ModeDims d;
    const Shape& s = e.shape;
    if (e.joint()) {
        const uint32_t r[4] = {s.m1, s.m2, s.nL * s.nV, 1}, a[4] = {s.m1, s.m2, e.joint_rank, 1};
        for (int j = 0; j < 4; ++j) d.rows[j] = r[j], d.atoms[j] = a[j];
    } else {
        for (int j = 0; j < 4; ++j) d.rows[j] = d.atoms[j] = s.dim(j);
    }
    return d;
}

const float* mode_matrix(const Ensemble& e, int j, uint32_t k) {
    static const float kOne = 1.f;
    if (e.joint() && j == 3) return &kOne;
    return e.mode[j].data() + uint64_t(k) * e.rows(j) * e.atoms(j);
}

void check_ensemble(const Ensemble& e) {
    if (e.K == 0) throw std::invalid_argument("dictionaries: K = 0 (need at least one dictionary)");
    if (e.K > layout::kMaxK)
        throw std::invalid_argument("dictionaries: K = " + std::to_string(e.K) + " exceeds " +
                                    std::to_string(layout::kMaxK) + " (membership is stored in one byte)");
    for (int j = 0; j < 4; ++j)
        if (e.shape.dim(j) == 0)
            throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " has size 0");
    const uint64_t pairs = uint64_t(e.shape.nL) * e.shape.nV;
    if (e.joint() && e.joint_rank > pairs)
        throw std::invalid_argument("dictionaries: joint rank " + std::to_string(e.joint_rank) +
                                    " exceeds the nL*nV = " + std::to_string(pairs) + " (light, view) pairs");
    for (int j = 0; j < 4; ++j) {
        const uint64_t want = uint64_t(e.K) * e.rows(j) * e.atoms(j);
        if (e.mode[j].size() != want)
            throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " holds " +
                                        std::to_string(e.mode[j].size()) + " values, expected " +
                                        (e.joint() && j == 2 ? "K*nL*nV*r = " : e.joint() && j == 3 ? "none (joint kind): " : "K*n*n = ") +
                                        std::to_string(want));
        for (float v : e.mode[j])
            if (!std::isfinite(v))
                throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " contains NaN or Inf");
    }
    if (e.shape.size() >= (uint64_t(1) << 24))
        throw std::invalid_argument("data point size m1*m2*nL*nV = " + std::to_string(e.shape.size()) +
                                    " must be < 2^24 (locations are stored in 3 bytes)");
    if (e.joint()) {
        // The energy error model and the polar update assume orthonormal columns of J.
        // J^T J through BLAS (A r^2 flops: 0.1 s at A = 22801, r = 512), float is ample against the tolerance.
        const uint64_t A = pairs, r = e.joint_rank;
        std::vector<float> G(r * r);
        for (uint32_t k = 0; k < e.K; ++k) {
            const float* J = e.mode[2].data() + uint64_t(k) * A * r;
            cblas_ssyrk(CblasColMajor, CblasUpper, CblasTrans, int(r), int(A), 1.f, J, int(A), 0.f, G.data(), int(r));
            double worst = 0;
            for (uint64_t b = 0; b < r; ++b)
                for (uint64_t a = 0; a <= b; ++a) worst = std::max(worst, std::fabs(double(G[b * r + a]) - (a == b ? 1.0 : 0.0)));
            if (worst > kJointOrthoTolerance)
                throw std::invalid_argument("dictionaries: joint basis of dictionary " + std::to_string(k) +
                                            " has max |J^T J - I| = " + std::to_string(worst) + " > " +
                                            std::to_string(kJointOrthoTolerance) + " (columns must be orthonormal)");
        }
    }
}

void check_encode_params(const Ensemble& e, const EncodeParams& p) {
    check_ensemble(e);
    const uint64_t n = e.core_size();
    if (p.tau == 0) throw std::invalid_argument("tau = 0: need at least one coefficient");
    if (p.tau > n)
        throw std::invalid_argument("tau = " + std::to_string(p.tau) + " exceeds the core size " + std::to_string(n) +
                                    (e.joint() ? " (m1*m2*r, joint rank r = " + std::to_string(e.joint_rank) + ")"
                                               : std::string(" (m1*m2*nL*nV)")));
    if (p.tau > layout::kMaxTau)
        throw std::invalid_argument("tau = " + std::to_string(p.tau) + " exceeds " + std::to_string(layout::kMaxTau) +
                                    " (counts are stored in 2 bytes)");
    if (!(p.epsilon >= 0) || !std::isfinite(p.epsilon))
        throw std::invalid_argument("epsilon = " + std::to_string(p.epsilon) + " must be finite and >= 0");
}

void check_finite(const float* X, uint64_t n, uint32_t count) {
    for (uint32_t p = 0; p < count; ++p)
        for (uint64_t i = 0; i < n; ++i)
            if (!std::isfinite(X[p * n + i]))
                throw std::invalid_argument("data point " + std::to_string(p) + " element " + std::to_string(i) +
                                            " is " + (std::isnan(X[p * n + i]) ? "NaN" : "Inf"));
}

uint32_t choose_membership(const std::vector<uint32_t>& count, const std::vector<double>& error,
                           const std::vector<uint8_t>& reached) {
    int best = -1;
    for (uint32_t k = 0; k < count.size(); ++k) {
        if (!reached[k]) continue;
        if (best < 0 || count[k] < count[best] || (count[k] == count[best] && error[k] < error[best]))
            best = int(k);
    }
    if (best >= 0) return uint32_t(best);
    best = 0;
    for (uint32_t k = 1; k < count.size(); ++k)
        if (error[k] < error[best]) best = int(k);
    return uint32_t(best);
}

std::array<std::vector<double>, 4> gram_matrices(const Ensemble& e) {
    std::array<std::vector<double>, 4> g;
    const ModeDims d = mode_dims(e);
    for (int j = 0; j < 4; ++j) {
        const uint64_t n = d.rows[j], c = d.atoms[j];
        g[j].assign(e.K * c * c, 0.0);
        for (uint32_t k = 0; k < e.K; ++k) {
            const float* U = mode_matrix(e, j, k);
            double* G = g[j].data() + k * c * c;
            for (uint64_t a = 0; a < c; ++a)
                for (uint64_t b = 0; b < c; ++b) {
                    double s = 0;
                    for (uint64_t r = 0; r < n; ++r) s += double(U[a * n + r]) * U[b * n + r];
                    G[b * c + a] = s;
                }
        }
    }
    return g;
}

}  // namespace btfz::engine
