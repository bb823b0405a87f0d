// Joint angular dictionaries (spec section 6.9) fitted from the data: the pair-mode basis J (the
// leading eigenvectors of the Gram of the (m1 m2) x (nL nV) unfoldings), which starts Algorithm 1
// for the joint kind, and the K = 1 truncated HOSVD of a material (U1, U2 from the patch-mode
// Grams, J from the pair-mode Gram) that `btfz compress --joint-rank R` fits without an ensemble.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <cblas.h>

#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/train.hpp"

namespace btfz::engine {

namespace {

using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic>;

constexpr uint32_t kBatch = 8;  // points read at a time (8 x 9 MB at the UBO2014 shape)

std::string gib(uint64_t bytes) {
    char b[32];
    std::snprintf(b, sizeof b, "%.2f GiB", double(bytes) / double(1ull << 30));
    return b;
}

// Calls f(x) with each data point as doubles (N values), in order.
template <class F>
void for_each_point(TrainingSet& data, F&& f) {
    const uint64_t N = data.shape().size(), P = data.count();
    std::vector<float> buf(uint64_t(kBatch) * N);
    std::vector<double> x(N);
    for (uint64_t first = 0; first < P; first += kBatch) {
        const uint32_t n = uint32_t(std::min<uint64_t>(kBatch, P - first));
        data.read(first, n, buf.data());
        for (uint32_t i = 0; i < n; ++i) {
            const float* src = buf.data() + uint64_t(i) * N;
            for (uint64_t q = 0; q < N; ++q) x[q] = src[q];
            f(x.data());
        }
    }
}

// The eigenvectors of the symmetric matrix G (upper triangle filled) for its `r` largest
// eigenvalues, in decreasing order, each with its largest-magnitude entry positive (deterministic).
Mat top_eigenvectors(Mat G, uint32_t r) {
    G.triangularView<Eigen::StrictlyLower>() = G.transpose().triangularView<Eigen::StrictlyLower>();
    Eigen::SelfAdjointEigenSolver<Mat> es(G);
    if (es.info() != Eigen::Success) throw std::runtime_error("pair-mode basis: eigen-decomposition failed");
    const Eigen::Index n = G.rows();
    Mat V(n, r);
    for (uint32_t c = 0; c < r; ++c) {
        V.col(c) = es.eigenvectors().col(n - 1 - c);
        Eigen::Index at = 0;
        V.col(c).cwiseAbs().maxCoeff(&at);
        if (V(at, c) < 0) V.col(c) = -V.col(c);
    }
    return V;
}

// Q of a thin QR of Y (n x l, l <= n): orthonormal columns spanning Y's.
Mat thin_q(const Mat& Y) {
    Eigen::HouseholderQR<Mat> qr(Y);
    return qr.householderQ() * Mat::Identity(Y.rows(), Y.cols());
}

std::vector<float> to_float(const Mat& V) {
    std::vector<float> out(uint64_t(V.rows()) * V.cols());
    for (Eigen::Index c = 0; c < V.cols(); ++c)
        for (Eigen::Index r = 0; r < V.rows(); ++r) out[uint64_t(c) * V.rows() + r] = float(V(r, c));
    return out;
}

}  // namespace

std::vector<float> pair_mode_basis(TrainingSet& data, uint32_t r, uint64_t seed) {
    const Shape s = data.shape();
    const uint32_t A = s.nL * s.nV, M12 = s.m1 * s.m2;
    if (r < 1 || r > A)
        throw std::invalid_argument("joint rank " + std::to_string(r) + " must be in 1.." + std::to_string(A) +
                                    " (nL*nV light-view pairs)");
    if (data.count() == 0) throw std::invalid_argument("pair-mode basis: the training set is empty");
    if (A <= kPairGramMax) {
        // Exact: G = sum_p X_p^T X_p (A x A), X_p the M12 x A unfolding (column j = pair j).
        const uint64_t bytes = uint64_t(A) * A * 8 * 3;  // G, its copy and the eigenvectors
        if (bytes > kPairBasisMaxBytes)
            throw std::runtime_error("pair-mode basis: the " + std::to_string(A) + " x " + std::to_string(A) +
                                     " pair Gram needs " + gib(bytes) + ", more than " + gib(kPairBasisMaxBytes));
        Mat G = Mat::Zero(A, A);
        for_each_point(data, [&](const double* x) {
            cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(A), int(M12), 1.0, x, int(M12), 1.0, G.data(), int(A));
        });
        return to_float(top_eigenvectors(G, r));
    }
    // Randomized range finder (Halko, Martinsson and Tropp 2011, Algorithm 4.4): l = r + 16 columns,
    // two power iterations, then the small l x l problem Q^T G Q.
    const uint32_t l = std::min(A, r + 16);
    const uint64_t bytes = uint64_t(A) * l * 8 * 4 + uint64_t(M12) * l * 8;
    if (bytes > kPairBasisMaxBytes)
        throw std::runtime_error("pair-mode basis: a randomized range finder of " + std::to_string(A) + " pairs x " +
                                 std::to_string(l) + " columns needs " + gib(bytes) + ", more than " +
                                 gib(kPairBasisMaxBytes) + "; use a smaller joint rank");
    Rng rng(seed * 0x2545F4914F6CDD1Dull + 17);
    Mat Q(A, l);
    for (Eigen::Index c = 0; c < Q.cols(); ++c)
        for (Eigen::Index i = 0; i < Q.rows(); ++i) Q(i, c) = rng.normal();
    Mat T(M12, l);
    auto apply_gram = [&](const Mat& In) {  // G In = sum_p X_p^T (X_p In)
        Mat Y = Mat::Zero(A, l);
        for_each_point(data, [&](const double* x) {
            cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, int(M12), int(l), int(A), 1.0, x, int(M12), In.data(),
                        int(A), 0.0, T.data(), int(M12));
            cblas_dgemm(CblasColMajor, CblasTrans, CblasNoTrans, int(A), int(l), int(M12), 1.0, x, int(M12), T.data(),
                        int(M12), 1.0, Y.data(), int(A));
        });
        return Y;
    };
    Q = thin_q(apply_gram(Q));
    for (int it = 0; it < 2; ++it) Q = thin_q(apply_gram(Q));
    Mat B = Mat::Zero(l, l);  // Q^T G Q = sum_p (X_p Q)^T (X_p Q)
    for_each_point(data, [&](const double* x) {
        cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, int(M12), int(l), int(A), 1.0, x, int(M12), Q.data(),
                    int(A), 0.0, T.data(), int(M12));
        cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(l), int(M12), 1.0, T.data(), int(M12), 1.0, B.data(),
                    int(l));
    });
    Mat V = Q * top_eigenvectors(B, r);
    for (Eigen::Index c = 0; c < V.cols(); ++c) {  // same sign rule as the exact path
        Eigen::Index at = 0;
        V.col(c).cwiseAbs().maxCoeff(&at);
        if (V(at, c) < 0) V.col(c) = -V.col(c);
    }
    return to_float(V);
}

Ensemble hosvd_joint_ensemble(TrainingSet& data, uint32_t r, uint64_t seed) {
    const Shape s = data.shape();
    const uint32_t m1 = s.m1, m2 = s.m2, A = s.nL * s.nV;
    Ensemble e;
    e.K = 1;
    e.shape = s;
    e.joint_rank = r;
    e.mode[2] = pair_mode_basis(data, r, seed);  // checks r and the set
    // Patch-mode Grams: G1 = X_(1) X_(1)^T (X_(1) = m1 x (m2 A), contiguous), G2 = sum_j S_j^T S_j over
    // the m1 x m2 slabs S_j of each pair.
    Mat G1 = Mat::Zero(m1, m1), G2 = Mat::Zero(m2, m2);
    for_each_point(data, [&](const double* x) {
        cblas_dsyrk(CblasColMajor, CblasUpper, CblasNoTrans, int(m1), int(uint64_t(m2) * A), 1.0, x, int(m1), 1.0,
                    G1.data(), int(m1));
        for (uint32_t j = 0; j < A; ++j)
            cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(m2), int(m1), 1.0, x + uint64_t(m1) * m2 * j, int(m1),
                        1.0, G2.data(), int(m2));
    });
    e.mode[0] = to_float(top_eigenvectors(G1, m1));
    e.mode[1] = to_float(top_eigenvectors(G2, m2));
    // Rounding to float: make the columns orthonormal in float's terms again (changes ~1e-7).
    for (int j = 0; j < 3; ++j) {
        const uint32_t n = e.rows(j), c = e.atoms(j);
        std::vector<double> U(e.mode[j].begin(), e.mode[j].end());
        orthonormalize(U.data(), n, c);
        for (uint64_t i = 0; i < U.size(); ++i) e.mode[j][i] = float(U[i]);
    }
    return e;
}

// The separable counterpart (spec 6.3): U1..U4 the eigenvectors of the four mode Grams, all kept.
// For a channel that `btfz compress --joint-rank R,0,0` leaves separable.
Ensemble hosvd_separable_ensemble(TrainingSet& data) {
    const Shape s = data.shape();
    const uint32_t m1 = s.m1, m2 = s.m2, nL = s.nL, nV = s.nV, A = nL * nV;
    if (data.count() == 0) throw std::invalid_argument("separable HOSVD: no data points");
    Ensemble e;
    e.K = 1;
    e.shape = s;
    e.joint_rank = 0;
    // x[i1 + m1 (i2 + m2 (l + nL v))]: G1 and G2 as for the joint fit; G3 = sum_v S_v^T S_v over the
    // (m1 m2) x nL slabs of each view; G4 = X^T X of the (m1 m2 nL) x nV unfolding.
    Mat G1 = Mat::Zero(m1, m1), G2 = Mat::Zero(m2, m2), G3 = Mat::Zero(nL, nL), G4 = Mat::Zero(nV, nV);
    const uint64_t slab = uint64_t(m1) * m2;
    for_each_point(data, [&](const double* x) {
        cblas_dsyrk(CblasColMajor, CblasUpper, CblasNoTrans, int(m1), int(uint64_t(m2) * A), 1.0, x, int(m1), 1.0,
                    G1.data(), int(m1));
        for (uint32_t j = 0; j < A; ++j)
            cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(m2), int(m1), 1.0, x + slab * j, int(m1), 1.0, G2.data(),
                        int(m2));
        for (uint32_t v = 0; v < nV; ++v)
            cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(nL), int(slab), 1.0, x + slab * nL * v, int(slab), 1.0,
                        G3.data(), int(nL));
        cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, int(nV), int(slab * nL), 1.0, x, int(slab * nL), 1.0, G4.data(),
                    int(nV));
    });
    const Mat* G[4] = {&G1, &G2, &G3, &G4};
    for (int j = 0; j < 4; ++j) {
        e.mode[j] = to_float(top_eigenvectors(*G[j], uint32_t(G[j]->rows())));
        const uint32_t n = e.rows(j);
        std::vector<double> U(e.mode[j].begin(), e.mode[j].end());
        orthonormalize(U.data(), n, n);
        for (uint64_t i = 0; i < U.size(); ++i) e.mode[j][i] = float(U[i]);
    }
    return e;
}

}  // namespace btfz::engine
