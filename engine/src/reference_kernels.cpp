// Plain C++ reference of every engine kernel (double accumulation), the yardstick for the Vulkan
// kernels in tests. Algorithm 2 of the SparseBTF supplement, written for clarity over speed.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "btfz/engine/kernels.hpp"
#include "reference_math.hpp"

namespace btfz::engine {

void ref_mode_product(const double* in, double* out, uint64_t A, uint64_t n_in, uint64_t n_out, uint64_t B,
                      const float* U, bool transpose) {
    // out[a, i, b] = sum_j in[a, j, b] * M(j, i); M(j, i) = U[j + rows i] (projection) or U[i + rows j].
    const uint64_t rows = transpose ? n_out : n_in;
    std::vector<double> acc(A);
    for (uint64_t b = 0; b < B; ++b)
        for (uint64_t i = 0; i < n_out; ++i) {
            std::fill(acc.begin(), acc.end(), 0.0);
            for (uint64_t j = 0; j < n_in; ++j) {
                const double w = transpose ? U[i + rows * j] : U[j + rows * i];
                const double* src = in + A * (j + n_in * b);
                for (uint64_t a = 0; a < A; ++a) acc[a] += w * src[a];
            }
            std::copy(acc.begin(), acc.end(), out + A * (i + n_out * b));
        }
}

void ref_transform(const Ensemble& e, uint32_t k, const double* in, double* out, bool inverse) {
    const ModeDims d = mode_dims(e);
    const uint64_t N = d.data_size(), C = d.core_size();
    const uint64_t n_first = inverse ? C : N;
    std::vector<double> tmp(std::max(N, C)), nxt(std::max(N, C));
    std::copy(in, in + n_first, tmp.begin());
    // Dimensions of the tensor as it goes: modes before j already transformed.
    uint64_t cur[4];
    for (int j = 0; j < 4; ++j) cur[j] = inverse ? d.atoms[j] : d.rows[j];
    for (int j = 0; j < 4; ++j) {
        const uint64_t n_in = cur[j], n_out = inverse ? d.rows[j] : d.atoms[j];
        uint64_t A = 1, B = 1;
        for (int m = 0; m < j; ++m) A *= cur[m];
        for (int m = j + 1; m < 4; ++m) B *= cur[m];
        ref_mode_product(tmp.data(), nxt.data(), A, n_in, n_out, B, mode_matrix(e, j, k), inverse);
        tmp.swap(nxt);
        cur[j] = n_out;
    }
    std::copy(tmp.begin(), tmp.begin() + (inverse ? N : C), out);
}

void ref_select_order(const float* S, uint64_t N, uint32_t tau, std::vector<uint32_t>& order) {
    order.resize(N);
    std::iota(order.begin(), order.end(), 0u);
    auto before = [S](uint32_t a, uint32_t b) {
        const float x = std::fabs(S[a]), y = std::fabs(S[b]);
        return x > y || (x == y && a < b);
    };
    std::nth_element(order.begin(), order.begin() + (tau - 1), order.end(), before);
    std::sort(order.begin(), order.begin() + tau, before);
    order.resize(tau);
}

double gram_entry(const std::array<std::vector<double>, 4>& G, const Ensemble& e, uint32_t k, uint32_t p,
                  uint32_t q) {
    const ModeDims d = mode_dims(e);
    double g = 1;
    uint32_t lp = p, lq = q;
    for (int j = 0; j < 4; ++j) {
        const uint32_t n = d.atoms[j];
        const uint32_t a = lp % n, b = lq % n;
        lp /= n;
        lq /= n;
        g *= G[j][uint64_t(k) * n * n + uint64_t(b) * n + a];
    }
    return g;
}

namespace {

class ReferenceKernels final : public Kernels {
public:
    std::string name() const override { return "cpu-reference"; }

    void set_ensemble(const Ensemble& e) override {
        check_ensemble(e);
        e_ = e;
        gram_ = gram_matrices(e);
    }

    void project(const float* X, uint32_t count, float* S) override {
        const uint64_t N = e_.shape.size(), C = e_.core_size();
        std::vector<double> in(N), out(C);
        for (uint32_t p = 0; p < count; ++p) {
            std::copy(X + p * N, X + (p + 1) * N, in.begin());
            for (uint32_t k = 0; k < e_.K; ++k) {
                ref_transform(e_, k, in.data(), out.data(), false);
                std::copy(out.begin(), out.end(), S + (uint64_t(p) * e_.K + k) * C);
            }
        }
    }

    void reconstruct(const float* S, const uint8_t* dict, uint32_t count, float* X) override {
        const uint64_t N = e_.shape.size(), C = e_.core_size();
        std::vector<double> in(C), out(N);
        for (uint32_t p = 0; p < count; ++p) {
            if (dict[p] >= e_.K)
                throw std::invalid_argument("reconstruct: dictionary " + std::to_string(dict[p]) + " >= K");
            std::copy(S + p * C, S + (p + 1) * C, in.begin());
            ref_transform(e_, dict[p], in.data(), out.data(), true);
            std::copy(out.begin(), out.end(), X + p * N);
        }
    }

    void encode(const float* X, uint32_t count, const EncodeParams& prm, PointCode* out) override {
        check_encode_params(e_, prm);
        const uint64_t N = e_.shape.size(), C = e_.core_size();
        check_finite(X, N, count);
        std::vector<float> S(e_.K * C);
        std::vector<uint32_t> order;
        for (uint32_t p = 0; p < count; ++p) {
            const float* x = X + p * N;
            double norm2 = 0;
            for (uint64_t i = 0; i < N; ++i) norm2 += double(x[i]) * x[i];
            project(x, 1, S.data());
            PointCode& pc = out[p];
            pc = PointCode{};
            pc.dict_count.assign(e_.K, 0);
            pc.dict_error.assign(e_.K, 0);
            std::vector<uint8_t> reached(e_.K, 0);
            std::vector<std::vector<uint32_t>> orders(e_.K);
            for (uint32_t k = 0; k < e_.K; ++k) {
                const float* s = S.data() + k * C;
                ref_select_order(s, C, prm.tau, order);
                double err = norm2;
                uint32_t n = 0;
                for (uint32_t z = 0; z < prm.tau; ++z) {
                    const double sz = s[order[z]];
                    double delta;
                    if (prm.error_model == ErrorModel::Energy) {
                        delta = -sz * sz;
                    } else {
                        double cross = 0;
                        for (uint32_t q = 0; q < z; ++q)
                            cross += double(s[order[q]]) * gram_entry(gram_, e_, k, order[q], order[z]);
                        delta = sz * sz * (gram_entry(gram_, e_, k, order[z], order[z]) - 2.0) +
                                2.0 * sz * cross;
                    }
                    err += delta;
                    n = z + 1;
                    if (prm.early_stop && err <= double(prm.epsilon) * double(N)) {
                        reached[k] = 1;
                        break;
                    }
                }
                if (!prm.early_stop) reached[k] = err <= double(prm.epsilon) * double(N);
                pc.dict_count[k] = n;
                pc.dict_error[k] = err / double(N);
                order.resize(n);
                orders[k] = order;
            }
            pc.membership = uint8_t(choose_membership(pc.dict_count, pc.dict_error, reached));
            const uint32_t a = pc.membership;
            pc.reached = reached[a] != 0;
            pc.error = pc.dict_error[a];
            for (uint32_t k = 0; k < e_.K; ++k) {
                if (!prm.keep_all && k != a) continue;
                std::vector<float> vals;
                for (uint32_t loc : orders[k]) vals.push_back(S[k * C + loc]);
                if (k == a) {
                    pc.locations = orders[k];
                    pc.values = vals;
                }
                if (prm.keep_all) {
                    pc.all_locations.push_back(orders[k]);
                    pc.all_values.push_back(vals);
                }
            }
        }
    }

private:
    Ensemble e_;
    std::array<std::vector<double>, 4> gram_;
};

}  // namespace

std::unique_ptr<Kernels> make_reference_kernels() { return std::make_unique<ReferenceKernels>(); }

}  // namespace btfz::engine
