// Helpers of the training tests: a Vulkan context, planted ensembles and their data, and the
// comparison of a trained ensemble with the planted one (atom order and signs free).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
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

// Mean squared cosine of the principal angles between the column spaces of two A x r orthonormal
// bases: ||Ja^T Jb||_F^2 / r (1: the same subspace).
inline double subspace_cos2(const float* Ja, const float* Jb, uint32_t A, uint32_t r) {
    double s = 0;
    for (uint32_t a = 0; a < r; ++a)
        for (uint32_t b = 0; b < r; ++b) {
            double d = 0;
            for (uint32_t i = 0; i < A; ++i) d += double(Ja[uint64_t(a) * A + i]) * Jb[uint64_t(b) * A + i];
            s += d * d;
        }
    return s / r;
}

// Algorithm 1 on `be` from a random start recovers a planted joint ensemble (K = 2, r = 8, 4 x 4 x 6 x 6,
// 100 points of 6 coefficients, noise 0.01): trained and planted dictionaries matched by the subspace
// of J, every mode's atoms found (up to order and sign), and 95% of the points assigned right.
inline void planted_joint_recovery(engine::TrainBackend& be, const char* label) {
    const Shape s{4, 4, 6, 6};
    const uint32_t K = 2, r = 8, nnz = 6, A = s.nL * s.nV;
    auto pl = planted(K, s, 100, nnz, 0.01, 11, r);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;
    p.K = K;
    p.tau = nnz;
    p.seed = 5;
    p.batch = 50;
    p.joint_rank = r;
    p.max_rounds = 16;
    auto st = engine::initial_train_state(s, p);  // J random too: the updates must find it
    REQUIRE(engine::train(data, p, be, st));
    REQUIRE(st.ensemble.joint_rank == r);
    double best = -1;
    uint32_t flip = 0;
    for (uint32_t f = 0; f < 2; ++f) {
        double sum = 0;
        for (uint32_t b = 0; b < K; ++b)
            sum += subspace_cos2(st.ensemble.mode[2].data() + uint64_t((b + f) % K) * A * r,
                                 pl.truth.mode[2].data() + uint64_t(b) * A * r, A, r);
        if (sum > best) best = sum, flip = f;
    }
    double worst = 1;
    for (uint32_t b = 0; b < K; ++b) {
        const uint32_t a = (b + flip) % K;
        worst = std::min(worst, subspace_cos2(st.ensemble.mode[2].data() + uint64_t(a) * A * r,
                                              pl.truth.mode[2].data() + uint64_t(b) * A * r, A, r));
        for (int j = 0; j < 3; ++j) {  // atoms of J (up to order and sign) and of U1, U2
            const uint32_t n = pl.truth.rows(j), c = pl.truth.atoms(j);
            double mean = 0;
            for (uint32_t w = 0; w < c; ++w) {
                double m = 0;
                for (uint32_t g = 0; g < c; ++g) {
                    double d = 0;
                    for (uint32_t i = 0; i < n; ++i) d += double(st.ensemble.at(j, a, i, g)) * pl.truth.at(j, b, i, w);
                    m = std::max(m, std::fabs(d));
                }
                mean += m / c;
            }
            INFO(label << ": dictionary " << b << " mode " << j + 1);
            CHECK(mean > 0.98);
        }
    }
    uint32_t iters = 0;
    for (auto& rr : st.rounds) iters += rr.iterations;
    std::printf("planted joint recovery (%s) K=%u r=%u: rounds %zu iterations %u, worst subspace cos^2 %.6f\n", label,
                K, r, st.rounds.size(), iters, worst);
    CHECK(worst > 0.99);
    auto assigned = assign(st.ensemble, pl.X, nnz);
    uint32_t right = 0;
    for (size_t i = 0; i < assigned.size(); ++i) right += assigned[i] == (pl.dict[i] + flip) % K;
    CHECK(right >= 0.95 * assigned.size());
}

}  // namespace btfz::test
