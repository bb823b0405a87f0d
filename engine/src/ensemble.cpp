// Seeded random orthonormal ensembles and orthonormality checks.
#include "btfz/engine/ensemble.hpp"
#include "orthonormal.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "btfz/engine/kernels.hpp"

namespace btfz::engine {

namespace {
uint64_t splitmix(uint64_t& x) {
    uint64_t z = (x += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
}  // namespace

Rng::Rng(uint64_t seed) {
    for (auto& s : s_) s = splitmix(seed);
}

uint64_t Rng::next() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
}

double Rng::uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }

double Rng::normal() {
    if (has_spare_) {
        has_spare_ = false;
        return spare_;
    }
    double u = 0;
    while (u <= 1e-300) u = uniform();
    const double v = uniform();
    const double r = std::sqrt(-2.0 * std::log(u));
    spare_ = r * std::sin(6.283185307179586 * v);
    has_spare_ = true;
    return r * std::cos(6.283185307179586 * v);
}

void orthonormalize(double* U, uint32_t n) { orthonormalize(U, n, n); }

void orthonormalize(double* U, uint32_t n, uint32_t cols) {
    std::vector<const double*> placed;
    for (uint32_t c = 0; c < cols; ++c) {
        double* col = U + uint64_t(c) * n;
        double norm = ortho::project_out(placed, n, col);
        if (norm < 1e-10) norm = ortho::unspanned_unit(placed, n, col);  // degenerate
        for (uint32_t r = 0; r < n; ++r) col[r] /= norm;
        placed.push_back(col);
    }
}

Ensemble random_orthonormal_ensemble(uint32_t K, const Shape& shape, uint64_t seed, uint32_t joint_rank) {
    Ensemble e;
    e.K = K;
    e.shape = shape;
    e.joint_rank = joint_rank;
    Rng rng(seed);
    for (int j = 0; j < e.mode_count(); ++j) {
        const uint32_t n = e.rows(j), c = e.atoms(j);
        e.mode[j].resize(uint64_t(K) * n * c);
        std::vector<double> U(uint64_t(n) * c);
        for (uint32_t k = 0; k < K; ++k) {
            for (auto& v : U) v = rng.normal();
            orthonormalize(U.data(), n, c);
            for (uint64_t i = 0; i < U.size(); ++i) e.mode[j][uint64_t(k) * n * c + i] = float(U[i]);
        }
    }
    return e;
}

double orthonormality_error(const Ensemble& e) {
    const auto g = gram_matrices(e);
    double worst = 0;
    for (int j = 0; j < e.mode_count(); ++j) {
        const uint64_t n = e.atoms(j);
        for (uint32_t k = 0; k < e.K; ++k)
            for (uint64_t a = 0; a < n; ++a)
                for (uint64_t b = 0; b < n; ++b)
                    worst = std::fmax(worst, std::fabs(g[j][k * n * n + b * n + a] - (a == b ? 1.0 : 0.0)));
    }
    return worst;
}

}  // namespace btfz::engine
