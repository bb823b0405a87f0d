// Helpers of the training tests: a Vulkan context, planted ensembles and their data, and the
// comparison of a trained ensemble with the planted one (atom order and signs free).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <numeric>
#include <vector>

#include "btfz/engine/context.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"

namespace btfz::test {

inline engine::Context& context() {
    static std::unique_ptr<engine::Context> ctx = [] {
        setenv("BTFZ_VALIDATION", "1", 0);
        return std::make_unique<engine::Context>();
    }();
    return *ctx;
}

struct Planted {
    Ensemble truth;
    std::vector<float> X;
    std::vector<uint8_t> dict;  // planted dictionary of each point
};

// count points; point p belongs to dictionary p % K and has nnz random coefficients
// (|s| in [1, 5], random sign) plus Gaussian noise of standard deviation `noise`. joint_rank > 0:
// the truth is of the joint angular kind (spec 6.9), coefficients in its m1 m2 r core.
inline Planted planted(uint32_t K, const Shape& s, uint32_t count, uint32_t nnz, double noise, uint64_t seed,
                       uint32_t joint_rank = 0) {
    Planted pl;
    pl.truth = engine::random_orthonormal_ensemble(K, s, seed, joint_rank);
    const uint64_t N = s.size(), C = pl.truth.core_size();
    engine::Rng rng(seed * 7919 + 1);
    std::vector<float> S(count * C, 0.f);
    pl.dict.resize(count);
    for (uint32_t p = 0; p < count; ++p) {
        pl.dict[p] = uint8_t(p % K);
        for (uint32_t z = 0; z < nnz; ++z) {
            const double mag = 1.0 + 4.0 * rng.uniform();
            S[p * C + rng.next() % C] = float(rng.uniform() < 0.5 ? -mag : mag);
        }
    }
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(pl.truth);
    pl.X.resize(count * N);
    ref->reconstruct(S.data(), pl.dict.data(), count, pl.X.data());
    for (auto& v : pl.X) v += float(noise * rng.normal());
    return pl;
}

// Subspace agreement of dictionary a of `got` with dictionary b of `want`: mean over the four modes
// and over want's atoms of max over got's atoms of |<u_got, u_want>| (1 = same atoms up to order
// and sign).
inline double agreement(const Ensemble& got, uint32_t a, const Ensemble& want, uint32_t b) {
    double total = 0;
    for (int j = 0; j < 4; ++j) {
        const uint32_t n = want.shape.dim(j);
        double sj = 0;
        for (uint32_t c = 0; c < n; ++c) {
            double best = 0;
            for (uint32_t i = 0; i < n; ++i) {
                double d = 0;
                for (uint32_t r = 0; r < n; ++r) d += double(got.at(j, a, r, i)) * want.at(j, b, r, c);
                best = std::max(best, std::fabs(d));
            }
            sj += best;
        }
        total += sj / n;
    }
    return total / 4;
}

// Best matching of trained to planted dictionaries (all permutations; K <= 6): perm[planted] = trained.
inline std::vector<uint32_t> match(const Ensemble& got, const Ensemble& want, double* mean_agreement,
                                   double* min_agreement) {
    std::vector<uint32_t> perm(want.K), best;
    std::iota(perm.begin(), perm.end(), 0u);
    double best_sum = -1;
    do {
        double s = 0;
        for (uint32_t b = 0; b < want.K; ++b) s += agreement(got, perm[b], want, b);
        if (s > best_sum) {
            best_sum = s;
            best = perm;
        }
    } while (std::next_permutation(perm.begin(), perm.end()));
    double mn = 1;
    for (uint32_t b = 0; b < want.K; ++b) mn = std::min(mn, agreement(got, best[b], want, b));
    if (mean_agreement) *mean_agreement = best_sum / want.K;
    if (min_agreement) *min_agreement = mn;
    return best;
}

// Hard assignment of each point to the dictionary with the least error at tau coefficients.
inline std::vector<uint32_t> assign(const Ensemble& e, const std::vector<float>& X, uint32_t tau) {
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(e);
    const uint64_t N = e.shape.size();
    const uint32_t count = uint32_t(X.size() / N);
    std::vector<engine::PointCode> codes(count);
    engine::EncodeParams ep;
    ep.tau = tau;
    ep.epsilon = 0;
    ep.early_stop = false;
    ref->encode(X.data(), count, ep, codes.data());
    std::vector<uint32_t> a(count);
    for (uint32_t p = 0; p < count; ++p)
        a[p] = uint32_t(std::min_element(codes[p].dict_error.begin(), codes[p].dict_error.end()) -
                        codes[p].dict_error.begin());
    return a;
}

inline double max_abs(const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m = std::max(m, std::fabs(x));
    return m;
}

}  // namespace btfz::test
