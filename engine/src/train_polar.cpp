// Orthogonal Procrustes update of Algorithm 1, line 20: U = Z (Z^T Z)^(-1/2), the polar factor of Z.
//
// Computed on the host in double through a cyclic Jacobi eigen-decomposition of Z^T Z. Why here and
// not Newton-Schulz on the device: the update costs O(K * sum_j n_j^3) once per iteration
// (about 10^9 flops for K = 8 at the UBO2014 shape, ~1 s), while the Z accumulation before it costs
// O(points * K * N * sum_j n_j) (~10^13 flops for 2880 points); the update is < 1e-4 of the work.
// Jacobi in double is exact to rounding even when Z is ill-conditioned or rank deficient (atoms
// that no point used), where Newton-Schulz in float converges slowly or not to an orthonormal U.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "btfz/engine/train.hpp"
#include "orthonormal.hpp"

namespace btfz::engine {

namespace {

// Eigen-decomposition of the symmetric n x n matrix A (column-major, destroyed): A = V diag(w) V^T.
void jacobi_eigen(std::vector<double>& A, uint32_t n, std::vector<double>& w, std::vector<double>& V) {
    V.assign(uint64_t(n) * n, 0.0);
    for (uint32_t i = 0; i < n; ++i) V[i * uint64_t(n) + i] = 1.0;
    auto a = [&](uint32_t r, uint32_t c) -> double& { return A[c * uint64_t(n) + r]; };
    for (int sweep = 0; sweep < 60; ++sweep) {
        double off = 0, diag = 0;
        for (uint32_t c = 0; c < n; ++c)
            for (uint32_t r = 0; r < n; ++r) (r == c ? diag : off) += a(r, c) * a(r, c);
        if (off <= 1e-30 * diag || off == 0) break;
        for (uint32_t p = 0; p + 1 < n; ++p)
            for (uint32_t q = p + 1; q < n; ++q) {
                const double apq = a(p, q);
                if (std::fabs(apq) < 1e-300) continue;
                const double theta = (a(q, q) - a(p, p)) / (2 * apq);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
                const double c = 1 / std::sqrt(t * t + 1), s = t * c;
                for (uint32_t k = 0; k < n; ++k) {  // A <- A J (columns p, q)
                    const double akp = a(k, p), akq = a(k, q);
                    a(k, p) = c * akp - s * akq;
                    a(k, q) = s * akp + c * akq;
                }
                for (uint32_t k = 0; k < n; ++k) {  // A <- J^T A (rows p, q)
                    const double apk = a(p, k), aqk = a(q, k);
                    a(p, k) = c * apk - s * aqk;
                    a(q, k) = s * apk + c * aqk;
                }
                for (uint32_t k = 0; k < n; ++k) {  // V <- V J
                    double& vp = V[p * uint64_t(n) + k];
                    double& vq = V[q * uint64_t(n) + k];
                    const double x = vp, y = vq;
                    vp = c * x - s * y;
                    vq = s * x + c * y;
                }
            }
    }
    w.resize(n);
    for (uint32_t i = 0; i < n; ++i) w[i] = a(i, i);
}

}  // namespace

bool polar_factor(const double* Z, uint32_t n, const float* fallback, std::vector<double>& U) {
    return polar_factor(Z, n, n, fallback, U);
}

bool polar_factor(const double* Z, uint32_t n, uint32_t c_count, const float* fallback, std::vector<double>& U) {
    // Z is n x c (n rows, c <= n columns, the joint kind's (nL nV) x r mode; square otherwise).
    const uint32_t c = c_count;
    if (c > n) throw std::invalid_argument("polar factor: more columns than rows");
    const uint64_t nc = uint64_t(n) * c, cc = uint64_t(c) * c;
    U.assign(nc, 0.0);
    double zmax = 0;
    for (uint64_t i = 0; i < nc; ++i) zmax = std::max(zmax, std::fabs(Z[i]));
    if (zmax == 0) {
        for (uint64_t i = 0; i < nc; ++i) U[i] = fallback[i];
        return false;
    }
    // A = Z^T Z (c x c, scaled by 1/zmax^2 to keep its range away from under/overflow; U is scale-free).
    std::vector<double> Zs(Z, Z + nc), A(cc, 0.0), w, V;
    for (auto& z : Zs) z /= zmax;
    for (uint32_t b = 0; b < c; ++b)
        for (uint32_t a = 0; a <= b; ++a) {
            double s = 0;
            for (uint32_t i = 0; i < n; ++i) s += Zs[a * uint64_t(n) + i] * Zs[b * uint64_t(n) + i];
            A[b * uint64_t(c) + a] = A[a * uint64_t(c) + b] = s;
        }
    jacobi_eigen(A, c, w, V);
    // Q's columns (n rows): q_i = Z v_i / sqrt(w_i) (orthonormal for w_i > 0). Then U = Q V^T, because
    // Z = Q diag(sqrt w) V^T and (Z^T Z)^(-1/2) = V diag(1/sqrt w) V^T.
    // Largest eigenvalues first so that rank-deficient directions are completed last.
    std::vector<uint32_t> order(c);
    for (uint32_t i = 0; i < c; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return w[a] > w[b] || (w[a] == w[b] && a < b); });
    const double wmax = std::max(w[order[0]], 1e-300);
    std::vector<double> Q(nc, 0.0);
    std::vector<double> q(n);
    std::vector<const double*> placed;
    for (uint32_t oi = 0; oi < c; ++oi) {
        const uint32_t i = order[oi];
        const double* v = V.data() + i * uint64_t(c);
        // Rank-deficient direction (relative eigenvalue below double rounding of Z^T Z): use the
        // previous dictionary's direction U_old v_i instead of Z v_i; Gram-Schmidt makes it orthogonal.
        const bool weak = w[i] <= 1e-24 * wmax * c;
        for (uint32_t r = 0; r < n; ++r) {
            double s = 0;
            for (uint32_t b = 0; b < c; ++b)
                s += (weak ? double(fallback[b * uint64_t(n) + r]) : Zs[b * uint64_t(n) + r]) * v[b];
            q[r] = s;
        }
        // Gram-Schmidt against the columns already placed (also cleans rounding in the
        // well-conditioned case, where it changes q by rounding only).
        double norm = ortho::project_out(placed, n, q.data());
        if (norm < 1e-8) norm = ortho::unspanned_unit(placed, n, q.data());  // degenerate even so
        double* dst = Q.data() + i * uint64_t(n);
        for (uint32_t r = 0; r < n; ++r) dst[r] = q[r] / norm;
        placed.push_back(dst);
    }
    // U = Q V^T: U[r, b] = sum_i Q[r, i] V[b, i].
    for (uint32_t b = 0; b < c; ++b)
        for (uint32_t r = 0; r < n; ++r) {
            double s = 0;
            for (uint32_t i = 0; i < c; ++i) s += Q[i * uint64_t(n) + r] * V[i * uint64_t(c) + b];
            U[b * uint64_t(n) + r] = s;
        }
    return true;
}

}  // namespace btfz::engine
