// Native CPU backend building blocks: parallel loop, BLAS mode products, exact top-tau selection
// and the error walk of Algorithm 2 (SparseBTF supplement), shared by native_kernels.cpp and
// native_train.cpp.
#include "native_math.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <exception>
#include <mutex>
#include <thread>

#include <cblas.h>

namespace btfz::engine::native {

void parallel_for(uint32_t n, uint32_t threads, const std::function<void(uint32_t, uint32_t)>& f) {
    const uint32_t T = std::max<uint32_t>(1, std::min(threads, n));
    if (T <= 1) {
        for (uint32_t i = 0; i < n; ++i) f(i, 0);
        return;
    }
    std::atomic<uint32_t> next{0};
    std::exception_ptr error;
    std::mutex m;
    auto work = [&](uint32_t w) {
        for (;;) {
            const uint32_t i = next.fetch_add(1);
            if (i >= n) return;
            try {
                f(i, w);
            } catch (...) {
                std::lock_guard<std::mutex> lock(m);
                if (!error) error = std::current_exception();
                next.store(n);
                return;
            }
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(T - 1);
    for (uint32_t w = 1; w < T; ++w) pool.emplace_back(work, w);
    work(0);
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

void set_blas_threads(int n) { openblas_set_num_threads(std::max(1, n)); }

void Prepared::set(const Ensemble& ens, bool with_gram) {
    e = ens;
    d = mode_dims(e);
    const uint32_t m1 = e.shape.m1, m2 = e.shape.m2, M = m1 * m2;
    fused12 = M <= 256;
    kron.clear();
    if (fused12) {
        kron.resize(uint64_t(e.K) * M * M);
        for (uint32_t k = 0; k < e.K; ++k) {
            const float* U1 = e.mode[0].data() + uint64_t(k) * m1 * m1;
            const float* U2 = e.mode[1].data() + uint64_t(k) * m2 * m2;
            float* W = kron.data() + uint64_t(k) * M * M;
            for (uint32_t y2 = 0; y2 < m2; ++y2)
                for (uint32_t y1 = 0; y1 < m1; ++y1)
                    for (uint32_t x2 = 0; x2 < m2; ++x2)
                        for (uint32_t x1 = 0; x1 < m1; ++x1)
                            W[(x1 + m1 * x2) + uint64_t(M) * (y1 + m1 * y2)] = U1[x1 + m1 * y1] * U2[x2 + m2 * y2];
        }
    }
    if (with_gram) gram = gram_matrices(e);
    else for (auto& g : gram) g.clear();
}

namespace {

// out[a, i, b] = sum_j in[a, j, b] W(j, i), input A x n_in x B, output A x n_out x B (a fastest),
// U rows x atoms column-major: projection W = U (n_in = rows, n_out = atoms: U^T applied) or, inverse,
// W = U^T (n_in = atoms, n_out = rows). Column-major GEMMs.
void mode_product(const float* in, float* out, uint64_t A, uint32_t n_in, uint32_t n_out, uint64_t B, const float* U,
                  bool inverse) {
    const int rows = int(inverse ? n_out : n_in);
    if (A == 1) {
        // Out (n_out x B) = W^T In (n_in x B).
        cblas_sgemm(CblasColMajor, inverse ? CblasNoTrans : CblasTrans, CblasNoTrans, int(n_out), int(B), int(n_in),
                    1.f, U, rows, in, int(n_in), 0.f, out, int(n_out));
        return;
    }
    const uint64_t slab_in = A * n_in, slab_out = A * n_out;
    for (uint64_t b = 0; b < B; ++b)
        cblas_sgemm(CblasColMajor, CblasNoTrans, inverse ? CblasTrans : CblasNoTrans, int(A), int(n_out), int(n_in), 1.f,
                    in + slab_in * b, int(A), U, rows, 0.f, out + slab_out * b, int(A));
}

}  // namespace

void transform(const Prepared& p, uint32_t k, const float* in, float* out, float* tmp, uint32_t modes, bool inverse,
               uint32_t in_atoms) {
    const ModeDims& d = p.d;
    const Shape& s = p.e.shape;
    if (in_atoms == kAuto) in_atoms = inverse ? kAllModes : 0u;
    uint64_t cur[4];
    for (int j = 0; j < 4; ++j) cur[j] = (in_atoms >> j) & 1u ? d.atoms[j] : d.rows[j];
    struct Step {
        uint64_t A, B;
        uint32_t n_in, n_out;
        const float* U;
    };
    Step steps[4];
    int count = 0;
    const uint64_t M = uint64_t(s.m1) * s.m2;
    auto add = [&](int j) {
        const uint32_t n_out = inverse ? d.rows[j] : d.atoms[j];
        if (p.e.joint() && j == 3) return;  // the joint kind's identity mode 4
        uint64_t A = 1, B = 1;
        for (int m = 0; m < j; ++m) A *= cur[m];
        for (int m = j + 1; m < 4; ++m) B *= cur[m];
        steps[count++] = {A, B, uint32_t(cur[j]), n_out, mode_matrix(p.e, j, k)};
        cur[j] = n_out;
    };
    if (p.fused12 && (modes & kMode1) && (modes & kMode2)) {
        // Modes 1 and 2 are square: one product with U2 (x) U1 over the first M elements.
        steps[count++] = {1, cur[2] * cur[3], uint32_t(M), uint32_t(M), p.kron.data() + k * M * M};
    } else {
        if (modes & kMode1) add(0);
        if (modes & kMode2) add(1);
    }
    if (modes & kMode3) add(2);
    if (modes & kMode4) add(3);
    if (count == 0) {
        std::memcpy(out, in, cur[0] * cur[1] * cur[2] * cur[3] * 4);
        return;
    }
    const uint64_t N = s.size();
    const float* src = in;
    for (int i = 0; i < count; ++i) {
        float* dst = i == count - 1 ? out : tmp + (i % 2) * N;  // the last step writes `out`
        mode_product(src, dst, steps[i].A, steps[i].n_in, steps[i].n_out, steps[i].B, steps[i].U, inverse);
        src = dst;
    }
}

void select_top(const float* S, uint64_t N, uint32_t tau, SelectScratch& sc, std::vector<uint32_t>& order) {
    // Key = (|s| bits << 32) | ~location: for non-negative floats the bit pattern orders like the
    // value, so decreasing keys are decreasing |s| and, for equal |s|, increasing location.
    // A histogram of the top 15 bits of |s| finds the bin holding the tau-th largest; only values in
    // that bin or above become candidates, then an exact partial sort orders them.
    sc.hist.assign(1u << 15, 0);
    auto abs_bits = [S](uint64_t i) {
        uint32_t b;
        std::memcpy(&b, S + i, 4);
        return b & 0x7fffffffu;
    };
    for (uint64_t i = 0; i < N; ++i) ++sc.hist[abs_bits(i) >> 16];
    uint32_t bin = 1u << 15;
    uint64_t above = 0;
    while (bin > 0 && above < tau) above += sc.hist[--bin];
    sc.keys.clear();
    sc.keys.reserve(above);
    for (uint64_t i = 0; i < N; ++i) {
        const uint32_t a = abs_bits(i);
        if ((a >> 16) >= bin) sc.keys.push_back((uint64_t(a) << 32) | uint32_t(~uint32_t(i)));
    }
    auto first = sc.keys.begin(), nth = first + (tau - 1);
    std::nth_element(first, nth, sc.keys.end(), std::greater<uint64_t>());
    std::sort(first, nth + 1, std::greater<uint64_t>());
    order.resize(tau);
    for (uint32_t z = 0; z < tau; ++z) order[z] = ~uint32_t(sc.keys[z] & 0xffffffffu);
}

uint32_t error_walk(const Prepared& p, uint32_t k, const std::vector<uint32_t>& order, const float* S,
                    double norm2, const EncodeParams& prm, double& err, bool& reached) {
    const Shape& s = p.e.shape;
    const double N = double(s.size());
    const double limit = double(prm.epsilon) * N;
    const uint32_t tau = uint32_t(order.size());
    err = norm2;
    reached = false;
    uint32_t n = 0;
    if (prm.error_model == ErrorModel::Energy) {
        // Orthonormal dictionaries: ||X - D s||^2 = ||X||^2 - sum of kept s^2 (Parseval).
        for (uint32_t z = 0; z < tau; ++z) {
            const double v = S[order[z]];
            err -= v * v;
            n = z + 1;
            if (prm.early_stop && err <= limit) {
                reached = true;
                break;
            }
        }
    } else {
        // Exact ||X - D s||^2 through the Kronecker Gram matrices: adding coefficient z changes the
        // error by s_z^2 (G_zz - 2) + 2 s_z sum_{q<z} s_q G_qz (same order of sums as the reference).
        const uint32_t dim[4] = {p.d.atoms[0], p.d.atoms[1], p.d.atoms[2], p.d.atoms[3]};
        const double* G[4];
        for (int j = 0; j < 4; ++j) G[j] = p.gram[j].data() + uint64_t(k) * dim[j] * dim[j];
        std::vector<uint32_t> idx(uint64_t(tau) * 4);
        std::vector<double> val(tau);
        for (uint32_t z = 0; z < tau; ++z) {
            uint32_t l = order[z];
            for (int j = 0; j < 4; ++j) {
                idx[uint64_t(z) * 4 + j] = l % dim[j];
                l /= dim[j];
            }
            val[z] = S[order[z]];
        }
        auto g = [&](uint32_t a, uint32_t b) {
            const uint32_t* ia = &idx[uint64_t(a) * 4];
            const uint32_t* ib = &idx[uint64_t(b) * 4];
            double r = 1;
            for (int j = 0; j < 4; ++j) r *= G[j][uint64_t(ib[j]) * dim[j] + ia[j]];
            return r;
        };
        for (uint32_t z = 0; z < tau; ++z) {
            double cross = 0;
            for (uint32_t q = 0; q < z; ++q) cross += val[q] * g(q, z);
            const double sz = val[z];
            err += sz * sz * (g(z, z) - 2.0) + 2.0 * sz * cross;
            n = z + 1;
            if (prm.early_stop && err <= limit) {
                reached = true;
                break;
            }
        }
    }
    if (!prm.early_stop) reached = err <= limit;
    return n;
}

}  // namespace btfz::engine::native
