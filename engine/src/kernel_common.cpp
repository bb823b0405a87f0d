// Parts shared by both kernel implementations: parameter checks, the membership rule, Gram matrices.
#include <cmath>
#include <string>

#include "btfz/engine/kernels.hpp"
#include "btfz/layout.hpp"

namespace btfz::engine {

void check_ensemble(const Ensemble& e) {
    if (e.K == 0) throw std::invalid_argument("dictionaries: K = 0 (need at least one dictionary)");
    if (e.K > layout::kMaxK)
        throw std::invalid_argument("dictionaries: K = " + std::to_string(e.K) + " exceeds " +
                                    std::to_string(layout::kMaxK) + " (membership is stored in one byte)");
    for (int j = 0; j < 4; ++j) {
        const uint64_t n = e.shape.dim(j);
        if (n == 0) throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " has size 0");
        if (e.mode[j].size() != uint64_t(e.K) * n * n)
            throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " holds " +
                                        std::to_string(e.mode[j].size()) + " values, expected K*n*n = " +
                                        std::to_string(uint64_t(e.K) * n * n));
        for (float v : e.mode[j])
            if (!std::isfinite(v))
                throw std::invalid_argument("dictionaries: mode " + std::to_string(j + 1) + " contains NaN or Inf");
    }
    if (e.shape.size() >= (uint64_t(1) << 24))
        throw std::invalid_argument("data point size m1*m2*nL*nV = " + std::to_string(e.shape.size()) +
                                    " must be < 2^24 (locations are stored in 3 bytes)");
}

void check_encode_params(const Ensemble& e, const EncodeParams& p) {
    check_ensemble(e);
    const uint64_t n = e.shape.size();
    if (p.tau == 0) throw std::invalid_argument("tau = 0: need at least one coefficient");
    if (p.tau > n)
        throw std::invalid_argument("tau = " + std::to_string(p.tau) + " exceeds the data point size " +
                                    std::to_string(n) + " (m1*m2*nL*nV)");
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
    for (int j = 0; j < 4; ++j) {
        const uint64_t n = e.shape.dim(j);
        g[j].assign(e.K * n * n, 0.0);
        for (uint32_t k = 0; k < e.K; ++k) {
            const float* U = e.mode[j].data() + k * n * n;
            double* G = g[j].data() + k * n * n;
            for (uint64_t a = 0; a < n; ++a)
                for (uint64_t b = 0; b < n; ++b) {
                    double s = 0;
                    for (uint64_t r = 0; r < n; ++r) s += double(U[a * n + r]) * U[b * n + r];
                    G[b * n + a] = s;
                }
        }
    }
    return g;
}

}  // namespace btfz::engine
