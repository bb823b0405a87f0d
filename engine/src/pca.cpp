// The PCA / truncated-SVD baseline of issue 8 (see pca.hpp): Gram matrices streamed in double,
// Eigen's SelfAdjointEigenSolver, the second factor by projection, fp16 rounding.
#include "btfz/engine/pca.hpp"

#include <cblas.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <stdexcept>
#include <string>
#include <thread>

#include "btfz/colour.hpp"
#include "btfz/half.hpp"

namespace btfz::engine {

namespace {

constexpr float kLogEps = 1e-5f;  // the log offset of btfz's pre-processing (REFERENCE section 2)

double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string mib(uint64_t bytes) { return std::to_string((bytes + (uint64_t(1) << 20) - 1) >> 20) + " MiB"; }

// Inverse BT.601 matrix (colour.hpp's yuv_to_rgb), row i = R, G, B.
constexpr float kYuvToRgb[3][3] = {{1.f, 0.f, 1.13983f}, {1.f, -0.39465f, -0.58060f}, {1.f, 2.03211f, 0.f}};

// Sum over RGB rows below the peak of (d rgb_i / d c_k)^2, for k = 0..2, at a source sample.
void sensitivity(PcaTransform t, const float rgb_in[3], double peak, double out[3]) {
    float rgb[3];
    for (int i = 0; i < 3; ++i) rgb[i] = std::max(rgb_in[i], 0.f);
    double J[3][3];  // J[i][k] = d rgb_i / d c_k
    if (t == PcaTransform::LinearRgb) {
        for (int i = 0; i < 3; ++i)
            for (int k = 0; k < 3; ++k) J[i][k] = i == k;
    } else if (t == PcaTransform::YuvOfLogRgb) {
        for (int i = 0; i < 3; ++i)
            for (int k = 0; k < 3; ++k) J[i][k] = (double(rgb[i]) + kLogEps) * kYuvToRgb[i][k];
    } else {
        float yuv[3];
        rgb_to_yuv(rgb, yuv);
        const double y1 = std::max(double(yuv[0]), 0.0) + kLogEps;  // Y + eps = exp(c0)
        const double c1 = yuv[1] / y1, c2 = yuv[2] / y1;
        const double d0[3] = {y1, c1 * y1, c2 * y1};  // d(Y, U, V) / d c0
        for (int i = 0; i < 3; ++i) {
            J[i][0] = kYuvToRgb[i][0] * d0[0] + kYuvToRgb[i][1] * d0[1] + kYuvToRgb[i][2] * d0[2];
            J[i][1] = kYuvToRgb[i][1] * y1;
            J[i][2] = kYuvToRgb[i][2] * y1;
        }
    }
    for (int k = 0; k < 3; ++k) {
        out[k] = 0;
        for (int i = 0; i < 3; ++i)
            if (rgb_in[i] < peak) out[k] += J[i][k] * J[i][k];
    }
}

}  // namespace

const char* pca_transform_name(PcaTransform t) {
    switch (t) {
        case PcaTransform::LinearRgb: return "rgb";
        case PcaTransform::LogYRatioUV: return "logY-U/Y-V/Y";
        case PcaTransform::YuvOfLogRgb: return "yuv-of-logRGB";
    }
    return "?";
}

const char* pca_allocation_name(PcaAllocation a) {
    switch (a) {
        case PcaAllocation::Weighted: return "weighted";
        case PcaAllocation::Eigenvalue: return "eigenvalue";
        case PcaAllocation::Equal: return "equal";
    }
    return "?";
}

void pca_forward(PcaTransform t, const float rgb_in[3], float c[3]) {
    if (t == PcaTransform::LinearRgb) {
        for (int i = 0; i < 3; ++i) c[i] = rgb_in[i];
        return;
    }
    float rgb[3];
    for (int i = 0; i < 3; ++i) rgb[i] = std::max(rgb_in[i], 0.f);
    if (t == PcaTransform::YuvOfLogRgb) {
        float l[3];
        for (int i = 0; i < 3; ++i) l[i] = std::log(rgb[i] + kLogEps);
        rgb_to_yuv(l, c);
        return;
    }
    float yuv[3];
    rgb_to_yuv(rgb, yuv);
    const float y1 = std::max(yuv[0], 0.f) + kLogEps;
    c[0] = std::log(y1);
    c[1] = yuv[1] / y1;
    c[2] = yuv[2] / y1;
}

void pca_inverse(PcaTransform t, const float c[3], float rgb[3]) {
    if (t == PcaTransform::LinearRgb) {
        for (int i = 0; i < 3; ++i) rgb[i] = c[i];
    } else if (t == PcaTransform::YuvOfLogRgb) {
        float l[3];
        yuv_to_rgb(c, l);
        for (int i = 0; i < 3; ++i) rgb[i] = std::exp(l[i]) - kLogEps;
    } else {
        const float y1 = std::exp(c[0]);
        const float yuv[3] = {y1 - kLogEps, c[1] * y1, c[2] * y1};
        yuv_to_rgb(yuv, rgb);
    }
}

// ---- PairImages ----

PairImages::PairImages(const io::Source& src, uint64_t cache_limit_bytes)
    : src_(src), w_(src.width()), h_(src.height()), nL_(uint32_t(src.lights().size())),
      nV_(uint32_t(src.views().size())) {
    if (w_ == 0 || h_ == 0 || nL_ == 0 || nV_ == 0)
        throw std::runtime_error(src.describe() + ": empty source (" + std::to_string(w_) + " x " +
                                 std::to_string(h_) + " texels, " + std::to_string(nL_) + " x " +
                                 std::to_string(nV_) + " directions)");
    const double bytes = 12.0 * double(texels()) * double(pairs());
    caching_ = bytes <= double(cache_limit_bytes);
    limit_ = cache_limit_bytes;
    cache_.resize(pairs());
}

void PairImages::check(const float* v, uint64_t n, uint32_t j, uint32_t y0, uint32_t rows) const {
    for (uint64_t i = 0; i < n; ++i) {
        if (std::isfinite(v[i])) continue;
        // Locate the value in the layout it was read in (one image, or a block of rows).
        uint32_t c, x, y, jj;
        if (rows == 0) {
            jj = j;
            c = uint32_t(i / texels());
            x = uint32_t(i % texels() % w_);
            y = uint32_t(i % texels() / w_);
        } else {
            const uint64_t block = uint64_t(rows) * w_;
            c = uint32_t(i / (block * pairs()));
            jj = uint32_t(i / block % pairs());
            x = uint32_t(i % block % w_);
            y = y0 + uint32_t(i % block / w_);
        }
        throw std::runtime_error(src_.describe() + ": non-finite value " + std::to_string(v[i]) + " at texel (" +
                                 std::to_string(x) + ", " + std::to_string(y) + "), light " +
                                 std::to_string(jj % nL_) + ", view " + std::to_string(jj / nL_) + ", channel " +
                                 "RGB"[c]);
    }
}

void PairImages::image(uint32_t j, float* out) const {
    if (j >= pairs()) throw std::out_of_range("PairImages: pair index");
    const uint64_t n = 3 * texels();
    if (!cache_[j].empty()) {
        std::copy(cache_[j].begin(), cache_[j].end(), out);
        return;
    }
    src_.read_image(j % nL_, j / nL_, out);
    ++reads_;
    check(out, n, j, 0, 0);
    // Kept while it fits: all of them when the whole source does, else the first pairs read (a
    // sample of pairs measured again and again, as compare's candidates and compress's refit tries do).
    if (caching_ || cached_ + 4 * n <= limit_) {
        cache_[j].assign(out, out + n);
        cached_ += 4 * n;
    }
}

void PairImages::load_all() const {
    if (!caching_) return;
    std::vector<float> tmp(3 * texels());
    for (uint32_t j = 0; j < pairs(); ++j)
        if (cache_[j].empty()) image(j, tmp.data());
}

void PairImages::rows(uint32_t y0, uint32_t rows, float* out) const {
    if (rows == 0 || y0 + uint64_t(rows) > h_) throw std::out_of_range("PairImages: rows");
    const uint64_t block = uint64_t(rows) * w_, T = texels();
    bool all = caching_;
    for (uint32_t j = 0; all && j < pairs(); ++j) all = !cache_[j].empty();
    if (all) {
        for (uint32_t c = 0; c < 3; ++c)
            for (uint32_t j = 0; j < pairs(); ++j)
                std::copy_n(&cache_[j][c * T + uint64_t(y0) * w_], block, out + (uint64_t(c) * pairs() + j) * block);
        return;
    }
    src_.read_rgb(0, y0, w_, rows, out);
    ++reads_;
    check(out, 3 * block * pairs(), 0, y0, rows);
}

// ---- analysis ----

double PcaChannelBasis::discarded(uint32_t k) const {
    double s = 0;
    // Smallest first, so the sum of a long tail of tiny values is not lost against the large ones.
    for (size_t i = eigenvalues.size(); i > k; --i) s += eigenvalues[i - 1];
    return s;
}

void pca_check_limits(uint64_t T, uint32_t P, const PcaLimits& limits, size_t transforms, uint64_t max_components) {
    const bool over_pairs = uint64_t(P) <= T;
    const uint64_t n = over_pairs ? P : T;
    const double gram_bytes = 8.0 * double(n) * double(n);
    if (2 * gram_bytes > double(limits.memory_limit_bytes))
        throw std::runtime_error("PCA baseline: the " + std::string(over_pairs ? "pairs" : "texels") + " x " +
                                 (over_pairs ? "pairs" : "texels") + " Gram matrix (" + std::to_string(n) + " x " +
                                 std::to_string(n) + " doubles, " + mib(uint64_t(gram_bytes)) +
                                 ", twice that with the eigen-solver) exceeds the memory limit of " +
                                 mib(limits.memory_limit_bytes) + " (memory_limit)");
    // The factors of every (transform, channel) stay in memory (float), with a double copy of the
    // angular bases while projecting; they count against the same limit.
    const uint64_t k = std::min(max_components, n);
    const double factor_bytes = double(3 * transforms) * double(k) * (4.0 * double(T + P) + (over_pairs ? 8.0 * P : 0));
    if (factor_bytes > double(limits.memory_limit_bytes))
        throw std::runtime_error("PCA baseline: factors of " + std::to_string(k) + " components in " +
                                 std::to_string(3 * transforms) + " channels (" + mib(uint64_t(factor_bytes)) +
                                 ") exceed the memory limit of " + mib(limits.memory_limit_bytes) + " (memory_limit)");
}

std::vector<PcaAnalysis> pca_analyse(const PairImages& img, const std::vector<PcaTransform>& transforms,
                                     uint32_t max_components, double peak, const PcaLimits& limits,
                                     PcaTiming* timing) {
    if (transforms.empty()) throw std::invalid_argument("pca_analyse: no transform");
    const uint64_t T = img.texels();
    const uint32_t P = img.pairs(), W = img.width(), H = img.height();
    const bool over_pairs = uint64_t(P) <= T;
    const uint64_t n = over_pairs ? P : T;
    const double gram_bytes = 8.0 * double(n) * double(n);
    const uint32_t kmax = uint32_t(std::min<uint64_t>(max_components, n));
    pca_check_limits(T, P, limits, transforms.size(), kmax);

    std::vector<PcaAnalysis> out(transforms.size());
    for (size_t i = 0; i < transforms.size(); ++i) {
        out[i].transform = transforms[i];
        out[i].texels = T;
        out[i].pairs = P;
        out[i].gram_over_pairs = over_pairs;
    }
    // (transform, channel) jobs, as many Gram matrices per source pass as the limit allows.
    const size_t jobs = 3 * transforms.size();
    // Each concurrent eigen-solver holds one more n x n; pca_check_limits made sure two fit.
    const size_t fit = size_t(double(limits.memory_limit_bytes) / gram_bytes);
    const uint32_t hw = std::max(1u, std::thread::hardware_concurrency());
    const size_t solvers = std::max<size_t>(1, std::min<size_t>(limits.threads ? limits.threads : hw, fit - 1));
    const size_t per_pass = std::max<size_t>(1, std::min<size_t>(jobs, fit - solvers));
    PcaTiming tm;
    img.load_all();

    for (size_t first = 0; first < jobs; first += per_pass) {
        const size_t count = std::min(per_pass, jobs - first);
        std::vector<std::vector<double>> gram(count, std::vector<double>(size_t(n) * n, 0.0));
        std::vector<double> energy(count, 0.0), weight(count, 0.0);
        double t0 = now();
        // Streaming blocks: rows of texels (Gram over pairs) or batches of pair images (over texels),
        // each converted to double per job, about 64 MiB of buffers in all.
        const uint64_t budget_values = std::max<uint64_t>(1, (uint64_t(64) << 20) / (8 * count));
        if (over_pairs) {
            const uint32_t rows = uint32_t(std::clamp<uint64_t>(budget_values / (uint64_t(P) * W), 1, H));
            std::vector<float> raw(3 * uint64_t(rows) * W * P);
            std::vector<std::vector<double>> M(count, std::vector<double>(uint64_t(rows) * W * P));
            for (uint32_t y0 = 0; y0 < H; y0 += rows) {
                const uint32_t r = std::min(rows, H - y0);
                const uint64_t B = uint64_t(r) * W;
                img.rows(y0, r, raw.data());
                for (uint32_t j = 0; j < P; ++j)
                    for (uint64_t t = 0; t < B; ++t) {
                        const float rgb[3] = {raw[(0 * uint64_t(P) + j) * B + t], raw[(1 * uint64_t(P) + j) * B + t],
                                              raw[(2 * uint64_t(P) + j) * B + t]};
                        size_t last_tr = size_t(-1);
                        float c[3];
                        double sens[3];
                        for (size_t q = 0; q < count; ++q) {
                            const size_t tr = (first + q) / 3, ch = (first + q) % 3;
                            if (tr != last_tr) {
                                pca_forward(transforms[tr], rgb, c);
                                sensitivity(transforms[tr], rgb, peak, sens);
                                last_tr = tr;
                            }
                            M[q][t + B * j] = c[ch];  // B x P, column-major
                            energy[q] += double(c[ch]) * c[ch];
                            weight[q] += sens[ch];
                        }
                    }
                for (size_t q = 0; q < count; ++q)
                    cblas_dsyrk(CblasColMajor, CblasLower, CblasTrans, int(P), int(B), 1.0, M[q].data(), int(B), 1.0,
                                gram[q].data(), int(P));
            }
        } else {
            const uint32_t batch = uint32_t(std::clamp<uint64_t>(budget_values / T, 1, P));
            std::vector<float> raw(3 * T);
            std::vector<std::vector<double>> M(count, std::vector<double>(T * batch));
            for (uint32_t j0 = 0; j0 < P; j0 += batch) {
                const uint32_t b = std::min(batch, P - j0);
                for (uint32_t jj = 0; jj < b; ++jj) {
                    img.image(j0 + jj, raw.data());
                    for (uint64_t t = 0; t < T; ++t) {
                        const float rgb[3] = {raw[t], raw[T + t], raw[2 * T + t]};
                        size_t last_tr = size_t(-1);
                        float c[3];
                        double sens[3];
                        for (size_t q = 0; q < count; ++q) {
                            const size_t tr = (first + q) / 3, ch = (first + q) % 3;
                            if (tr != last_tr) {
                                pca_forward(transforms[tr], rgb, c);
                                sensitivity(transforms[tr], rgb, peak, sens);
                                last_tr = tr;
                            }
                            M[q][t + T * jj] = c[ch];  // T x b, column-major
                            energy[q] += double(c[ch]) * c[ch];
                            weight[q] += sens[ch];
                        }
                    }
                }
                for (size_t q = 0; q < count; ++q)
                    cblas_dsyrk(CblasColMajor, CblasLower, CblasNoTrans, int(T), int(b), 1.0, M[q].data(), int(T), 1.0,
                                gram[q].data(), int(T));
            }
        }
        ++tm.source_passes;
        tm.gram_seconds += now() - t0;

        t0 = now();
        // The pass's decompositions are independent: up to `solvers` at once, each job's result
        // the same whatever the order.
        std::atomic<size_t> next{0};
        std::vector<std::string> failed(count);
        std::vector<std::exception_ptr> thrown(count);  // e.g. bad_alloc, rethrown after the join
        auto work = [&]() {
            for (size_t q; (q = next++) < count;) {
                try {
                    PcaChannelBasis& b = out[(first + q) / 3].ch[(first + q) % 3];
                    b.energy = energy[q];
                    b.rgb_weight = weight[q] / (double(T) * P);
                    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es;
                    {
                        Eigen::Map<const Eigen::MatrixXd> G(gram[q].data(), Eigen::Index(n), Eigen::Index(n));
                        es.compute(G);  // reads the lower triangle, which dsyrk filled
                    }
                    std::vector<double>().swap(gram[q]);
                    if (es.info() != Eigen::Success) {
                        failed[q] = std::string("PCA baseline: eigen-decomposition failed (") +
                                    pca_transform_name(out[(first + q) / 3].transform) + ", channel " +
                                    char('0' + (first + q) % 3) + ")";
                        continue;
                    }
                    // Eigen orders ascending; btfz keeps them descending.
                    const Eigen::VectorXd& ev = es.eigenvalues();
                    b.eigenvalues.resize(n);
                    for (uint64_t i = 0; i < n; ++i) b.eigenvalues[i] = std::max(0.0, ev[Eigen::Index(n - 1 - i)]);
                    // Keep the leading eigenvectors: the angular basis (over pairs) or texel basis (over texels).
                    b.rank = kmax;
                    std::vector<float>& side = over_pairs ? b.angular : b.texel;
                    side.resize(n * kmax);
                    for (uint32_t k = 0; k < kmax; ++k)
                        for (uint64_t r = 0; r < n; ++r)
                            side[r + n * k] = float(es.eigenvectors()(Eigen::Index(r), Eigen::Index(n - 1 - k)));
                } catch (...) {
                    thrown[q] = std::current_exception();
                }
            }
        };
        std::vector<std::thread> pool;
        for (size_t i = 1; i < std::min(solvers, count); ++i) pool.emplace_back(work);
        work();
        for (auto& th : pool) th.join();
        for (auto& e : thrown)
            if (e) std::rethrow_exception(e);
        for (const auto& f : failed)
            if (!f.empty()) throw std::runtime_error(f);
        tm.eigen_seconds += now() - t0;
    }

    // Second factor by projection, one more pass over the source for every transform, in double:
    // texel weights = A V (Gram over pairs, by blocks of rows) or angular factors = A^T U (over
    // texels, pair by pair).
    const double t0 = now();
    for (auto& a : out)
        for (auto& b : a.ch) (over_pairs ? b.texel : b.angular).assign((over_pairs ? T : P) * uint64_t(kmax), 0.f);
    if (kmax > 0 && over_pairs) {
        std::vector<std::vector<double>> basis;  // per (transform, channel): P x kmax in double
        for (auto& a : out)
            for (auto& b : a.ch) basis.emplace_back(b.angular.begin(), b.angular.end());
        const uint32_t rows = uint32_t(std::clamp<uint64_t>((uint64_t(2) << 20) / (uint64_t(P) * W), 1, H));
        std::vector<float> raw(3 * uint64_t(rows) * W * P);
        std::vector<double> M(3 * uint64_t(rows) * W * P), R(uint64_t(rows) * W * kmax);
        for (uint32_t y0 = 0; y0 < H; y0 += rows) {
            const uint32_t r = std::min(rows, H - y0);
            const uint64_t B = uint64_t(r) * W;
            img.rows(y0, r, raw.data());
            for (size_t ai = 0; ai < out.size(); ++ai) {
                for (uint64_t i = 0; i < B * P; ++i) {
                    const float rgb[3] = {raw[i], raw[B * P + i], raw[2 * B * P + i]};
                    float v[3];
                    pca_forward(out[ai].transform, rgb, v);
                    for (int ch = 0; ch < 3; ++ch) M[ch * B * P + i] = v[ch];  // B x P column-major
                }
                for (int ch = 0; ch < 3; ++ch) {
                    cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, int(B), int(kmax), int(P), 1.0,
                                &M[ch * B * P], int(B), basis[3 * ai + ch].data(), int(P), 0.0, R.data(), int(B));
                    std::vector<float>& tex = out[ai].ch[ch].texel;
                    for (uint32_t k = 0; k < kmax; ++k)
                        for (uint64_t t = 0; t < B; ++t) tex[T * k + uint64_t(y0) * W + t] = float(R[t + B * k]);
                }
            }
        }
        ++tm.source_passes;
    } else if (kmax > 0) {
        std::vector<float> raw(3 * T), c(3 * T);
        for (uint32_t j = 0; j < P; ++j) {
            img.image(j, raw.data());
            for (auto& a : out) {
                for (uint64_t t = 0; t < T; ++t) {
                    const float rgb[3] = {raw[t], raw[T + t], raw[2 * T + t]};
                    float v[3];
                    pca_forward(a.transform, rgb, v);
                    for (int ch = 0; ch < 3; ++ch) c[ch * T + t] = v[ch];
                }
                for (int ch = 0; ch < 3; ++ch) {
                    PcaChannelBasis& b = a.ch[ch];
                    const float* x = &c[ch * T];
                    for (uint32_t k = 0; k < kmax; ++k) {  // angular[j, k] = sum_t A[t, j] U[t, k]
                        const float* col = &b.texel[T * k];
                        double s = 0;
                        for (uint64_t t = 0; t < T; ++t) s += double(x[t]) * col[t];
                        b.angular[j + uint64_t(P) * k] = float(s);
                    }
                }
            }
        }
        ++tm.source_passes;
    }
    tm.factor_seconds = now() - t0;
    if (timing) *timing = tm;
    return out;
}

std::array<uint32_t, 3> pca_allocate(const PcaAnalysis& a, uint64_t bytes, PcaAllocation rule) {
    const uint64_t total = bytes / a.component_bytes();
    std::array<uint32_t, 3> r{0, 0, 0};
    uint64_t left = total;
    if (rule == PcaAllocation::Equal) {
        for (int c = 0; c < 3; ++c) r[c] = uint32_t(std::min<uint64_t>(total / 3 + (uint64_t(c) < total % 3), a.ch[c].rank));
        return r;
    }
    // Every component costs the same bytes in every channel, so greedy per byte is greedy on the
    // (weighted) eigenvalue itself: repeatedly take the channel whose next component removes most.
    while (left > 0) {
        int best = -1;
        double best_gain = -1;
        for (int c = 0; c < 3; ++c) {
            if (r[c] >= a.ch[c].rank) continue;
            const double w = rule == PcaAllocation::Weighted ? a.ch[c].rgb_weight : 1.0;
            const double g = w * a.ch[c].eigenvalues[r[c]];
            if (g > best_gain) {
                best_gain = g;
                best = c;
            }
        }
        if (best < 0) break;
        ++r[best];
        --left;
    }
    return r;
}

PcaModel pca_model(const PcaAnalysis& a, const std::array<uint32_t, 3>& ranks, bool fp16) {
    PcaModel m;
    m.transform = a.transform;
    m.texels = a.texels;
    m.pairs = a.pairs;
    const uint64_t T = a.texels, P = a.pairs;
    for (int c = 0; c < 3; ++c) {
        const PcaChannelBasis& b = a.ch[c];
        if (ranks[c] > b.rank)
            throw std::invalid_argument("pca_model: rank " + std::to_string(ranks[c]) + " above the analysed " +
                                        std::to_string(b.rank));
        m.ranks[c] = ranks[c];
        m.texel[c].assign(b.texel.begin(), b.texel.begin() + T * ranks[c]);
        m.angular[c].assign(b.angular.begin(), b.angular.begin() + P * ranks[c]);
        for (uint32_t k = 0; k < ranks[c]; ++k) {
            float* u = &m.texel[c][T * k];
            float* v = &m.angular[c][P * k];
            float mu = 0, mv = 0;
            for (uint64_t t = 0; t < T; ++t) mu = std::max(mu, std::fabs(u[t]));
            for (uint64_t j = 0; j < P; ++j) mv = std::max(mv, std::fabs(v[j]));
            if (mu > 0 && mv > 0) {
                const float s = std::sqrt(mu / mv);
                for (uint64_t t = 0; t < T; ++t) u[t] /= s;
                for (uint64_t j = 0; j < P; ++j) v[j] *= s;
            }
            if (fp16) {
                for (uint64_t t = 0; t < T; ++t) u[t] = half_to_float(float_to_half(u[t]));
                for (uint64_t j = 0; j < P; ++j) v[j] = half_to_float(float_to_half(v[j]));
            }
        }
    }
    return m;
}

void PcaModel::channels(uint32_t j, float* out) const {
    for (int c = 0; c < 3; ++c) {
        float* o = out + c * texels;
        std::fill(o, o + texels, 0.f);
        for (uint32_t k = 0; k < ranks[c]; ++k) {
            const float v = angular[c][j + uint64_t(pairs) * k];
            const float* u = &texel[c][texels * k];
            for (uint64_t t = 0; t < texels; ++t) o[t] += u[t] * v;
        }
    }
}

void PcaModel::rgb_image(uint32_t j, float* out, float* channels_out) const {
    std::vector<float> local;
    float* ch = channels_out;
    if (!ch) {
        local.resize(3 * texels);
        ch = local.data();
    }
    channels(j, ch);
    for (uint64_t t = 0; t < texels; ++t) {
        const float c[3] = {ch[t], ch[texels + t], ch[2 * texels + t]};
        float rgb[3];
        pca_inverse(transform, c, rgb);
        for (int i = 0; i < 3; ++i) out[i * texels + t] = rgb[i];
    }
}

}  // namespace btfz::engine
