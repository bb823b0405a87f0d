// The representation ceiling of issue 13 (definitions in btfz/engine/ceiling.hpp).
#include "btfz/engine/ceiling.hpp"

#include <cblas.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>

#include "btfz/colour.hpp"
#include "btfz/engine/border_refit.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/preprocess.hpp"

namespace btfz::engine {

namespace {

double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}


// A tensor of up to five modes, mode 0 fastest; the last mode is the patch.
struct Dims {
    std::array<uint64_t, 5> d{};
    int modes = 0;
    uint64_t inner(int k) const {
        uint64_t n = 1;
        for (int i = 0; i < k; ++i) n *= d[i];
        return n;
    }
    uint64_t outer(int k) const {
        uint64_t n = 1;
        for (int i = k + 1; i < modes; ++i) n *= d[i];
        return n;
    }
    uint64_t size() const { return inner(modes); }
};

// G (dk x dk, column-major, full) = sum of the mode-k unfolding's X_(k) X_(k)^T.
std::vector<double> mode_gram(const float* X, const Dims& dm, int k) {
    const uint64_t in = dm.inner(k), dk = dm.d[k], out = dm.outer(k);
    std::vector<double> G(dk * dk, 0.0);
    std::vector<float> t(dk * dk, 0.f);
    auto flush = [&]() {
        for (uint64_t c = 0; c < dk; ++c)
            for (uint64_t r = c; r < dk; ++r) G[r + dk * c] += t[r + dk * c];
        std::fill(t.begin(), t.end(), 0.f);
    };
    if (in == 1) {
        const uint64_t chunk = 4096;
        for (uint64_t o = 0; o < out; o += chunk) {
            const uint64_t n = std::min(chunk, out - o);
            cblas_ssyrk(CblasColMajor, CblasLower, CblasNoTrans, int(dk), int(n), 1.f, X + o * dk, int(dk), 0.f,
                        t.data(), int(dk));
            flush();
        }
    } else {
        const uint64_t per_flush = std::max<uint64_t>(1, 4096 / in);
        for (uint64_t o = 0; o < out; ++o) {
            cblas_ssyrk(CblasColMajor, CblasLower, CblasTrans, int(dk), int(in), 1.f, X + o * in * dk, int(in), 1.f,
                        t.data(), int(dk));
            if ((o + 1) % per_flush == 0 || o + 1 == out) flush();
        }
    }
    for (uint64_t c = 0; c < dk; ++c)
        for (uint64_t r = c + 1; r < dk; ++r) G[c + dk * r] = G[r + dk * c];
    return G;
}

// out = in x_k M, M (dk x dk, column-major: M[r + dk i] multiplies mode index i into r).
void mode_product(const float* in_data, float* out_data, const Dims& dm, int k, const float* M) {
    const uint64_t in = dm.inner(k), dk = dm.d[k], out = dm.outer(k);
    if (in == 1) {
        cblas_sgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, int(dk), int(out), int(dk), 1.f, M, int(dk), in_data,
                    int(dk), 0.f, out_data, int(dk));
        return;
    }
    for (uint64_t o = 0; o < out; ++o)
        cblas_sgemm(CblasColMajor, CblasNoTrans, CblasTrans, int(in), int(dk), int(dk), 1.f, in_data + o * in * dk,
                    int(in), M, int(dk), 0.f, out_data + o * in * dk, int(in));
}

// The bases of one channel: per mode an orthonormal dk x dk matrix U (columns), as float U and U^T.
struct Basis {
    std::vector<std::vector<float>> U, Ut;
};

Basis fit(const float* X, const Dims& dm) {
    Basis b;
    for (int k = 0; k + 1 < dm.modes; ++k) {
        const uint32_t dk = uint32_t(dm.d[k]);
        const std::vector<double> E = ceiling_eigenvectors(mode_gram(X, dm, k), dk);
        std::vector<float> U(uint64_t(dk) * dk), Ut(uint64_t(dk) * dk);
        for (uint64_t j = 0; j < dk; ++j)
            for (uint64_t i = 0; i < dk; ++i) {
                U[i + dk * j] = float(E[i + dk * j]);
                Ut[j + dk * i] = float(E[i + dk * j]);
            }
        b.U.push_back(std::move(U));
        b.Ut.push_back(std::move(Ut));
    }
    return b;
}

void transform_with(const float* X, float* S, std::vector<float>& tmp, const Dims& dm,
                    const std::vector<std::vector<float>>& M) {
    const uint64_t n = dm.size();
    tmp.resize(n);
    const int modes = dm.modes - 1;
    std::vector<float> cur(X, X + n);
    for (int k = 0; k < modes; ++k) {
        mode_product(cur.data(), tmp.data(), dm, k, M[k].data());
        cur.swap(tmp);
    }
    std::copy(cur.begin(), cur.end(), S);
}
void transform(const float* X, float* S, std::vector<float>& tmp, const Dims& dm, const Basis& b, bool inverse) {
    transform_with(X, S, tmp, dm, inverse ? b.U : b.Ut);
}

// Inverse of the joint transform from a sparse core: the (l, v) mode first, one column of UA per
// kept coefficient, then the two spatial modes densely.
void joint_decode(const std::vector<std::pair<uint64_t, float>>& kept, float* R, const Dims& dm, const Basis& b) {
    const uint64_t q = dm.d[0] * dm.d[1], A = dm.d[2], P = dm.d[3], D = q * A;
    std::vector<float> core(P * D, 0.f), tt(A * q);
    const float* UA = b.U[2].data();
    size_t i = 0;
    for (uint64_t p = 0; p < P; ++p) {
        std::fill(tt.begin(), tt.end(), 0.f);
        for (; i < kept.size() && kept[i].first / D == p; ++i) {
            const uint64_t idx = kept[i].first % D, e = idx % q, a = idx / q;
            cblas_saxpy(int(A), kept[i].second, UA + A * a, 1, tt.data() + A * e, 1);
        }
        float* c = core.data() + p * D;
        for (uint64_t e = 0; e < q; ++e)
            for (uint64_t a = 0; a < A; ++a) c[e + q * a] = tt[a + A * e];
    }
    std::vector<float> tmp(P * D);
    mode_product(core.data(), tmp.data(), dm, 0, b.U[0].data());
    mode_product(tmp.data(), R, dm, 1, b.U[1].data());
}

// Border-aware values (issue 14, CeilingParams::border_refit = B > 0; border_refit.hpp): each
// patch's kept coefficients (patch * D + index, ascending) refitted with the border texels that face
// another patch weighted 1 + B, against the patch's full core S.
void border_refit(std::vector<std::pair<uint64_t, float>>& kept, const float* S, const Dims& dm, const Basis& b,
                  double B, uint64_t px_count, uint64_t py_count) {
    const uint64_t D = dm.inner(dm.modes - 1);
    const BorderRefit fit(b.U[0].data(), uint32_t(dm.d[0]), b.U[1].data(), uint32_t(dm.d[1]), B);
    std::vector<uint32_t> loc;
    std::vector<double> v;
    for (size_t i = 0; i < kept.size();) {
        const uint64_t p = kept[i].first / D;
        size_t j = i;
        loc.clear();
        for (; j < kept.size() && kept[j].first / D == p; ++j) loc.push_back(uint32_t(kept[j].first % D));
        v.resize(loc.size());
        fit.refit(patch_sides(p, px_count, py_count), loc.data(), loc.size(), S + p * D, v.data());
        for (size_t t = 0; t < loc.size(); ++t) kept[i + t].second = half_to_float(float_to_half(float(v[t])));
        i = j;
    }
}

// Patch origins along an axis of n texels, patch side m, overlap o: every m (o = 0; the last patch
// may leave the image, as io::PatchStream's edge patches do), or every m - o with the last origin at
// n - m (o > 0, n >= m).
std::vector<uint32_t> patch_origins(uint32_t n, uint32_t m, uint32_t o) {
    std::vector<uint32_t> v;
    if (o == 0) {
        for (uint32_t x = 0; x < n; x += m) v.push_back(x);
        return v;
    }
    for (uint32_t x = 0;; x += m - o) {
        if (x + m >= n) {
            v.push_back(n - m);
            return v;
        }
        v.push_back(x);
    }
}

// The window of ceiling.hpp at index i of a side of m texels with overlap o.
double window(uint32_t i, uint32_t m, uint32_t o) {
    return std::min({1.0, double(i + 1) / (o + 1), double(m - i) / (o + 1)});
}

// One patch's share of a texel: the patch, the texel's offset lx + m1 ly in it, and a_p.
struct Tap {
    uint32_t patch, local;
    float a;
};

// Kept coefficients (patch * D + index, ascending, fp16-exact values) as a reader of a LAYQ file
// with drop_bits d decodes them (spec 6.10, btfz::quantise_values): per patch, values in the f16 bit
// domain against the patch's largest |value|; those the codes cannot hold are dropped.
std::vector<std::pair<uint64_t, float>> quantised(const std::vector<std::pair<uint64_t, float>>& kept, uint64_t P,
                                                  uint64_t D, unsigned d) {
    Material m;
    m.channels.resize(1);
    SparseChannel& ch = m.channels[0];
    ch.counts.assign(P, 0);
    for (const auto& kv : kept) {
        const uint64_t patch = kv.first / D;
        if (ch.counts[patch] == 0xFFFF) throw std::invalid_argument("ceiling: more than 65535 coefficients in a patch");
        ++ch.counts[patch];
        ch.locations.push_back(uint32_t(kv.first % D));
        ch.values.push_back(float_to_half(kv.second));
    }
    const Material q = quantise_values(m, d);
    std::vector<std::pair<uint64_t, float>> out;
    uint64_t first = 0;
    for (uint64_t patch = 0; patch < P; ++patch) {
        const uint32_t n = q.channels[0].counts[patch];
        for (uint64_t i = first; i < first + n; ++i)
            out.push_back({patch * D + q.channels[0].locations[i], half_to_float(q.channels[0].values[i])});
        first += n;
    }
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

const char* ceiling_weighting_name(CeilingWeighting w) {
    return w == CeilingWeighting::None ? "none" : w == CeilingWeighting::Channel ? "channel" : "coefficient";
}

const char* ceiling_representation_name(CeilingRepresentation r) {
    return r == CeilingRepresentation::Separable ? "separable" : "joint";
}

std::vector<double> ceiling_eigenvectors(const std::vector<double>& gram, uint32_t n) {
    if (gram.size() != uint64_t(n) * n) throw std::invalid_argument("ceiling_eigenvectors: the matrix is not n x n");
    Eigen::Map<const Eigen::MatrixXd> G(gram.data(), Eigen::Index(n), Eigen::Index(n));
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
    if (es.info() != Eigen::Success)
        throw std::runtime_error("ceiling: eigen-decomposition of a " + std::to_string(n) + " x " + std::to_string(n) +
                                 " Gram matrix failed");
    std::vector<double> E(uint64_t(n) * n);
    for (uint32_t j = 0; j < n; ++j)
        for (uint32_t i = 0; i < n; ++i) E[i + uint64_t(n) * j] = es.eigenvectors()(i, Eigen::Index(n - 1 - j));
    return E;
}

std::vector<uint64_t> ceiling_top(const std::vector<float>& keys, uint64_t n) {
    n = std::min<uint64_t>(n, keys.size());
    std::vector<uint64_t> out;
    if (n == 0) return out;
    std::vector<float> c(keys);
    std::nth_element(c.begin(), c.begin() + (n - 1), c.end(), std::greater<float>());
    const float thr = c[n - 1];
    std::vector<float>().swap(c);
    uint64_t greater = 0;
    for (float k : keys) greater += k > thr;
    uint64_t equal_left = n - greater;
    out.reserve(n);
    for (uint64_t i = 0; i < keys.size(); ++i) {
        if (keys[i] > thr) {
            out.push_back(i);
        } else if (keys[i] == thr && equal_left) {
            out.push_back(i);
            --equal_left;
        }
    }
    return out;
}

CeilingResult ceiling(const io::Source& src, const CeilingParams& p) {
    const double t_all = now();
    auto log = [&](const std::string& s) {
        if (p.log) p.log(s);
    };
    if (p.m1 == 0 || p.m2 == 0) throw std::invalid_argument("ceiling: the patch size must be at least 1 x 1");
    if (!p.log_space && !p.linear_space) throw std::invalid_argument("ceiling: no working space chosen");
    if (!p.separable && !p.joint && !p.pca) throw std::invalid_argument("ceiling: nothing to compute");
    if (p.latents.empty() && p.counts.empty()) throw std::invalid_argument("ceiling: no budget given");
    if (!(p.coefficient_bytes > 0) || !std::isfinite(p.coefficient_bytes) || p.coefficient_bytes > 64)
        throw std::invalid_argument("ceiling: coefficient bytes must be a number in (0, 64]");
    if (!(p.chroma_weight > 0) || !std::isfinite(p.chroma_weight))
        throw std::invalid_argument("ceiling: the chroma weight must be a finite number > 0");
    if (p.value_drop_bits > 10)
        throw std::invalid_argument("ceiling: value drop bits " + std::to_string(p.value_drop_bits) +
                                    " is not 0 (exact f16) or 1..10 (spec 6.10)");
    CeilingResult r;
    r.source = src.describe();
    r.width = src.width();
    r.height = src.height();
    r.nL = uint32_t(src.lights().size());
    r.nV = uint32_t(src.views().size());
    r.m1 = p.m1;
    r.m2 = p.m2;
    const uint32_t W = r.width, H = r.height, nL = r.nL, nV = r.nV, A = nL * nV;
    if (W == 0 || H == 0 || A == 0) throw std::invalid_argument(r.source + ": the source is empty");
    const uint32_t o = p.overlap;
    const std::string patch_name = std::to_string(p.m1) + " x " + std::to_string(p.m2) + " patch";
    if (o > 0 && (2 * o > p.m1 || 2 * o > p.m2))
        throw std::invalid_argument("ceiling: an overlap of " + std::to_string(o) + " texels is more than half the " +
                                    patch_name);
    if (o > 0 && (W < p.m1 || H < p.m2))
        throw std::invalid_argument("ceiling: the " + std::to_string(W) + " x " + std::to_string(H) +
                                    " source is smaller than one " + patch_name + ", which overlapping patches need");
    if (!(p.border_refit >= 0) || !std::isfinite(p.border_refit))
        throw std::invalid_argument("ceiling: the border refit weight must be a finite number >= 0");
    if (p.border_refit > 0 && o > 0)
        throw std::invalid_argument("ceiling: the border refit is for the plain grid, not overlapping patches");
    const std::vector<uint32_t> xs = patch_origins(W, p.m1, o), ys = patch_origins(H, p.m2, o);
    const uint32_t px_count = uint32_t(xs.size());
    r.patches = px_count * uint32_t(ys.size());
    r.overlap = o;
    r.stride_x = p.m1 - o;
    r.stride_y = p.m2 - o;
    const uint64_t P = r.patches, T = uint64_t(W) * H;
    const uint64_t D = uint64_t(p.m1) * p.m2 * A;
    // Overlapping patches: every texel's taps (tap_start[t] .. tap_start[t + 1]) and the seam borders
    // at every patch edge.
    std::vector<uint32_t> tap_start;
    std::vector<Tap> taps;
    SeamBorders borders;
    if (o > 0) {
        tap_start.reserve(T + 1);
        for (uint32_t y = 0; y < H; ++y)
            for (uint32_t x = 0; x < W; ++x) {
                tap_start.push_back(uint32_t(taps.size()));
                double sum = 0;
                const size_t first = taps.size();
                for (uint32_t iy = 0; iy < ys.size(); ++iy) {
                    if (y < ys[iy] || y >= ys[iy] + p.m2) continue;
                    for (uint32_t ix = 0; ix < xs.size(); ++ix) {
                        if (x < xs[ix] || x >= xs[ix] + p.m1) continue;
                        const uint32_t lx = x - xs[ix], ly = y - ys[iy];
                        const double w = window(lx, p.m1, o) * window(ly, p.m2, o);
                        taps.push_back({ix + px_count * iy, lx + p.m1 * ly, float(w)});
                        sum += w;
                    }
                }
                for (size_t q = first; q < taps.size(); ++q) taps[q].a = float(taps[q].a / sum);
            }
        tap_start.push_back(uint32_t(taps.size()));
        r.taps_per_texel = double(taps.size()) / double(T);
        borders.x.assign(W - 1, 0);
        borders.y.assign(H - 1, 0);
        for (uint32_t x0 : xs) {
            if (x0 > 0) borders.x[x0 - 1] = 1;
            if (x0 + p.m1 < W) borders.x[x0 + p.m1 - 1] = 1;
        }
        for (uint32_t y0 : ys) {
            if (y0 > 0) borders.y[y0 - 1] = 1;
            if (y0 + p.m2 < H) borders.y[y0 + p.m2 - 1] = 1;
        }
    }
    const bool squared_keys = p.weighting == CeilingWeighting::Coefficient || o > 0;
    r.overhead_bytes = 9 * P;
    for (uint32_t L : p.latents) {
        if (L == 0) throw std::invalid_argument("ceiling: a latent budget of 0");
        if (2 * T * L < r.overhead_bytes)
            throw std::invalid_argument("ceiling: " + std::to_string(L) + " latents (" + std::to_string(2 * T * L) +
                                        " bytes) do not hold the " + std::to_string(r.overhead_bytes) +
                                        " bytes of membership and counts");
    }
    const uint64_t comp = 2 * (T + A);
    if (p.pca)
        for (uint32_t L : p.latents)
            if (2 * T * L < comp)
                throw std::invalid_argument("ceiling: " + std::to_string(L) +
                                            " latents do not hold one PCA component (" + std::to_string(comp) +
                                            " bytes)");

    PairImages img(src, p.cache_limit_bytes);
    const std::vector<uint32_t> pairs = choose_pairs(img.pairs(), 0, 1);
    r.peak = source_percentile(img, pairs, 99.9);
    if (!(r.peak > 0))
        throw std::runtime_error(r.source + ": the 99.9th percentile of the source is " + std::to_string(r.peak) +
                                 " (a black source has no PSNR)");
    log("peak " + std::to_string(r.peak));

    for (int space = 0; space < 2; ++space) {
        const bool is_log = space == 0;
        if (is_log ? !p.log_space : !p.linear_space) continue;
        if (!p.separable && !p.joint) continue;
        const double t_space = now();
        io::PreprocessOptions opt;
        opt.log = is_log;
        opt.ratio_chroma = p.ratio_chroma;
        opt.normalize = p.normalize;
        opt.log_epsilon = p.epsilon;
        const Preprocess pre = io::compute_statistics(src, opt);
        std::array<std::vector<float>, 3> X;
        for (auto& x : X) x.resize(P * D);
        if (o == 0) {
            io::PatchStream ps(src, pre, p.m1, p.m2);
            const uint32_t batch = 16;
            for (uint32_t q = 0; q < P; q += batch) {
                const uint32_t k = std::min<uint32_t>(batch, uint32_t(P) - q);
                ps.read(q, k, X[0].data() + q * D, X[1].data() + q * D, X[2].data() + q * D);
            }
        }  // else the overlapping patches are filled from the pair images below
        // w_c: mean over the samples of sum_i (d rgb_i / d c)^2, outputs at or above the peak skipped.
        // J2[c] (per coefficient weighting): the same sum per sample, in the patches' layout (0 for
        // texels outside the image, which edge patches repeat).
        std::array<double, 3> w{0, 0, 0};
        // Overlapping patches: J2 also carries a_p^2 (times w_c, applied below, for the channel weighting).
        std::array<std::vector<float>, 3> J2;
        if (squared_keys)
            for (auto& x : J2) x.assign(P * D, 0.f);
        {
            std::vector<float> im(3 * T);
            for (uint32_t j = 0; j < A; ++j) {
                img.image(j, im.data());
                const double sd = pre.normalize ? pre.stddev[j] : 1.0;
                for (uint64_t t = 0; t < T; ++t) {
                    double js[3] = {0, 0, 0};
                    const float px[3] = {im[t], im[T + t], im[2 * T + t]};
                    double J[3][3];
                    channel_jacobian(pre, px, J);
                    for (int i = 0; i < 3; ++i) {
                        if (!(px[i] < r.peak)) continue;
                        for (int k = 0; k < 3; ++k) js[k] += (sd * J[i][k]) * (sd * J[i][k]);
                    }
                    for (int k = 0; k < 3; ++k) w[k] += js[k];
                    if (o > 0) {
                        float cv[3];
                        io::forward_sample(pre, j, px, cv);
                        const bool coef = p.weighting == CeilingWeighting::Coefficient;
                        for (uint32_t q = tap_start[t]; q < tap_start[t + 1]; ++q) {
                            const uint64_t idx =
                                uint64_t(taps[q].patch) * D + taps[q].local + uint64_t(p.m1) * p.m2 * j;
                            const double a2 = double(taps[q].a) * taps[q].a;
                            for (int k = 0; k < 3; ++k) {
                                X[k][idx] = cv[k];
                                J2[k][idx] = float(a2 * (coef ? js[k] : 1.0));
                            }
                        }
                    } else if (p.weighting == CeilingWeighting::Coefficient) {
                        const uint32_t x = uint32_t(t % W), y = uint32_t(t / W);
                        const uint64_t idx = (x / p.m1 + uint64_t(px_count) * (y / p.m2)) * D + (x % p.m1) +
                                             uint64_t(p.m1) * ((y % p.m2) + uint64_t(p.m2) * j);
                        for (int k = 0; k < 3; ++k) J2[k][idx] = float(js[k]);
                    }
                }
            }
            for (double& x : w) x /= double(T) * A;
            w[1] *= p.chroma_weight;  // `btfz compress --budget-chroma`: more of the budget to colour
            w[2] *= p.chroma_weight;
            if (o > 0 && p.weighting == CeilingWeighting::Channel)
                for (int k = 0; k < 3; ++k)
                    for (float& x : J2[k]) x = float(x * w[k]);
        }
        for (int c = 0; c < 3; ++c)
            for (uint64_t i = 0; i < P * D; ++i)
                if (!std::isfinite(X[c][i]))
                    throw std::runtime_error(r.source + ": a non-finite value in the " +
                                             std::string(is_log ? "log" : "linear") + " working space (patch " +
                                             std::to_string(i / D) + ", channel " + std::to_string(c) +
                                             "): negative or zero reflectance?");
        log(std::string(is_log ? "log" : "linear") + " space read, weights " + std::to_string(w[0]) + ", " +
            std::to_string(w[1]) + ", " + std::to_string(w[2]));

        for (int rep = 0; rep < 2; ++rep) {
            const CeilingRepresentation R = rep == 0 ? CeilingRepresentation::Separable : CeilingRepresentation::JointAngular;
            if (rep == 0 ? !p.separable : !p.joint) continue;
            const double t0 = now();
            CeilingSeries s;
            s.representation = R;
            s.log = is_log;
            s.weights = w;
            s.weighting = p.weighting;
            s.total_coefficients = 3 * P * D;
            Dims dm;
            if (rep == 0) {
                dm.d = {p.m1, p.m2, nL, nV, P};
                dm.modes = 5;
                s.dictionary_bytes_per_channel =
                    2 * (uint64_t(p.m1) * p.m1 + uint64_t(p.m2) * p.m2 + uint64_t(nL) * nL + uint64_t(nV) * nV);
            } else {
                dm.d = {p.m1, p.m2, A, P, 0};
                dm.modes = 4;
                s.dictionary_bytes_per_channel =
                    2 * (uint64_t(p.m1) * p.m1 + uint64_t(p.m2) * p.m2 + uint64_t(A) * A);
            }
            std::array<Basis, 3> basis;
            std::array<std::vector<float>, 3> S;
            std::vector<float> tmp;
            for (int c = 0; c < 3; ++c) {
                basis[c] = fit(X[c].data(), dm);
                S[c].resize(P * D);
                transform(X[c].data(), S[c].data(), tmp, dm, basis[c], false);
            }
            std::vector<float> keys(3 * P * D);
            if (squared_keys) {
                // Per coefficient: sum over the samples of J2 (x) b_o(x)^2, b_o = the product of the
                // modes' columns, i.e. J2 transformed by the elementwise squares of U^T.
                std::vector<float> wc(P * D);
                for (int c = 0; c < 3; ++c) {
                    std::vector<std::vector<float>> sq = basis[c].Ut;
                    for (auto& m : sq)
                        for (float& x : m) x *= x;
                    transform_with(J2[c].data(), wc.data(), tmp, dm, sq);
                    for (uint64_t i = 0; i < P * D; ++i)
                        keys[c * P * D + i] = std::sqrt(std::max(wc[i], 0.f)) * std::fabs(S[c][i]);
                }
            } else {
                for (int c = 0; c < 3; ++c) {
                    const float sw = float(std::sqrt(p.weighting == CeilingWeighting::Channel ? w[c] : 1.0));
                    for (uint64_t i = 0; i < P * D; ++i) keys[c * P * D + i] = sw * std::fabs(S[c][i]);
                }
            }
            std::vector<float>().swap(tmp);
            s.fit_seconds = now() - t0;
            log(std::string(ceiling_representation_name(R)) + (is_log ? " log" : " linear") + ": fitted in " +
                std::to_string(s.fit_seconds) + " s");

            std::vector<std::pair<uint32_t, uint64_t>> targets;  // latents (0: a count), coefficients
            const double cb = p.coefficient_bytes;
            // The most coefficients a budget holds beside `fixed` bytes, at cb bytes each (rounded up).
            auto fits = [&](uint64_t budget, uint64_t fixed) {
                return budget <= fixed ? uint64_t(0) : uint64_t(std::floor(double(budget - fixed) / cb));
            };
            auto price = [&](uint64_t n) { return uint64_t(std::ceil(cb * double(n))); };
            for (uint32_t L : p.latents) targets.push_back({L, fits(2 * T * L, r.overhead_bytes)});
            for (uint64_t n : p.counts) targets.push_back({0, n});
            std::array<std::vector<float>, 3> Rc;
            for (auto& x : Rc) x.resize(P * D);
            // The columns the coefficients `top` use, per channel and mode, and the bases' bytes at them.
            auto columns = [&](const std::vector<uint64_t>& top, CeilingPoint& pt) {
                pt.used_columns = {};
                pt.truncated_dictionary_bytes = 0;
                for (uint64_t i : top) {
                    const int c = int(i / (P * D));
                    uint64_t idx = (i % (P * D)) % D;
                    for (int k = 0; k + 1 < dm.modes; ++k) {
                        pt.used_columns[c][k] = std::max(pt.used_columns[c][k], uint32_t(idx % dm.d[k]) + 1);
                        idx /= dm.d[k];
                    }
                }
                for (int c = 0; c < 3; ++c)
                    for (int k = 0; k + 1 < dm.modes; ++k)
                        pt.truncated_dictionary_bytes += 2 * dm.d[k] * pt.used_columns[c][k];
            };
            struct Target {
                uint32_t latents;
                uint64_t n;
                bool counted;
            };
            std::vector<Target> all_targets;
            for (const auto& tg : targets) all_targets.push_back({tg.first, tg.second, false});
            if (p.count_dictionaries)
                for (uint32_t L : p.latents) all_targets.push_back({L, fits(2 * T * L, r.overhead_bytes), true});
            // The coefficients in ranking order (key descending, ties to the lowest index), as many as
            // the largest target keeps: every target's selection is a prefix of it.
            uint64_t n_max = 0;
            for (const auto& tg : all_targets) n_max = std::max(n_max, tg.n);
            std::vector<uint64_t> order = ceiling_top(keys, n_max);
            std::stable_sort(order.begin(), order.end(), [&](uint64_t a, uint64_t b) { return keys[a] > keys[b]; });
            for (const auto& tg : all_targets) {
                CeilingPoint pt;
                pt.latents = tg.latents;
                pt.budget = tg.latents ? 2 * T * tg.latents : 0;
                pt.dictionary_counted = tg.counted;
                uint64_t n = std::min<uint64_t>(tg.n, order.size());
                if (tg.counted) {
                    // The largest n whose coefficients and truncated bases fit the budget: the bases'
                    // bytes only grow along the order, so scan it once.
                    std::array<std::array<uint32_t, 4>, 3> used{};
                    uint64_t dict = 0, best = 0;
                    for (uint64_t k = 0; k < n; ++k) {
                        const uint64_t i = order[k];
                        const int c = int(i / (P * D));
                        uint64_t idx = (i % (P * D)) % D;
                        for (int m = 0; m + 1 < dm.modes; ++m) {
                            const uint32_t col = uint32_t(idx % dm.d[m]) + 1;
                            if (col > used[c][m]) {
                                dict += 2 * dm.d[m] * (col - used[c][m]);
                                used[c][m] = col;
                            }
                            idx /= dm.d[m];
                        }
                        if (r.overhead_bytes + price(k + 1) + dict <= pt.budget) best = k + 1;
                    }
                    n = best;
                }
                std::vector<uint64_t> top(order.begin(), order.begin() + n);
                std::sort(top.begin(), top.end());
                columns(top, pt);
                pt.coefficients = top.size();
                pt.bytes = r.overhead_bytes + price(pt.coefficients) + (tg.counted ? pt.truncated_dictionary_bytes : 0);
                std::array<std::vector<std::pair<uint64_t, float>>, 3> kept;
                for (uint64_t i : top) {
                    const int c = int(i / (P * D));
                    const uint64_t local = i % (P * D);
                    kept[c].push_back({local, half_to_float(float_to_half(S[c][local]))});
                }
                if (p.border_refit > 0)
                    for (int c = 0; c < 3; ++c)
                        border_refit(kept[c], S[c].data(), dm, basis[c], p.border_refit, px_count, ys.size());
                if (p.value_drop_bits)
                    for (auto& k : kept) k = quantised(k, P, D, p.value_drop_bits);
                for (int c = 0; c < 3; ++c) {
                    pt.per_channel[c] = kept[c].size();
                    if (rep == 0) {
                        std::vector<float> core(P * D, 0.f), t2;
                        for (const auto& kv : kept[c]) core[kv.first] = kv.second;
                        transform(core.data(), Rc[c].data(), t2, dm, basis[c], true);
                    } else {
                        joint_decode(kept[c], Rc[c].data(), dm, basis[c]);
                    }
                }
                const QualityFigures f = measure(
                    img, pairs, r.peak, p.m1, p.m2, pt.bytes, [&](uint32_t j, const float*, float* out) {
                        if (o > 0) {
                            const uint64_t pj = uint64_t(p.m1) * p.m2 * j;
                            for (uint64_t t = 0; t < T; ++t) {
                                float cv[3] = {0, 0, 0};
                                for (uint32_t q = tap_start[t]; q < tap_start[t + 1]; ++q) {
                                    const uint64_t idx = uint64_t(taps[q].patch) * D + taps[q].local + pj;
                                    for (int c = 0; c < 3; ++c) cv[c] += taps[q].a * Rc[c][idx];
                                }
                                float rgb[3];
                                io::inverse_sample(pre, j, cv, rgb);
                                for (int i = 0; i < 3; ++i) out[i * T + t] = rgb[i];
                            }
                            return;
                        }
                        for (uint32_t y = 0; y < H; ++y)
                            for (uint32_t x = 0; x < W; ++x) {
                                const uint64_t patch = x / p.m1 + uint64_t(px_count) * (y / p.m2);
                                const uint64_t idx =
                                    patch * D + (x % p.m1) + uint64_t(p.m1) * ((y % p.m2) + uint64_t(p.m2) * j);
                                const float cv[3] = {Rc[0][idx], Rc[1][idx], Rc[2][idx]};
                                float rgb[3];
                                io::inverse_sample(pre, j, cv, rgb);
                                const uint64_t t = uint64_t(y) * W + x;
                                for (int i = 0; i < 3; ++i) out[i * T + t] = rgb[i];
                            }
                    }, nullptr, o > 0 ? &borders : nullptr);
                pt.psnr_rgb = f.psnr_rgb;
                pt.seam_score = f.seam_score;
                pt.psnr_log = f.psnr_log;
                pt.colour_error = f.colour_error;
                pt.colour_error_weighted = f.colour_error_weighted;
                pt.delta_e00 = f.delta_e00;
                pt.mse = f.mse;
                log(std::string(ceiling_representation_name(R)) + (is_log ? " log" : " linear") + " " +
                    std::to_string(pt.coefficients) + " coefficients" + (tg.counted ? " (dictionaries counted)" : "") + ": PSNR " + std::to_string(pt.psnr_rgb) + " dB");
                (tg.counted ? s.counted_points : s.points).push_back(pt);
            }
            s.seconds = now() - t0;
            r.series.push_back(std::move(s));
        }
        log(std::string(is_log ? "log" : "linear") + " space done in " + std::to_string(now() - t_space) + " s");
    }

    if (p.pca && !p.latents.empty()) {
        const double t0 = now();
        uint64_t max_budget = 0;
        for (uint32_t L : p.latents) max_budget = std::max<uint64_t>(max_budget, 2 * T * L);
        pca_check_limits(T, A, p.pca_params.limits, p.pca_params.transforms.size(), max_budget / comp);
        const auto analyses = pca_analyse(img, p.pca_params.transforms,
                                          uint32_t(std::min<uint64_t>(max_budget / comp, 1u << 30)), r.peak,
                                          p.pca_params.limits);
        // compare()'s baseline sweep: every transform x allocation at the budget, the best by psnr_rgb.
        for (uint32_t L : p.latents) {
            CeilingPcaPoint pt;
            pt.latents = L;
            pt.budget = 2 * T * L;
            bool have = false;
            for (const PcaAnalysis& a : analyses) {
                std::set<std::array<uint32_t, 3>> tried;
                for (PcaAllocation rule : p.pca_params.allocations) {
                    const auto ranks = pca_allocate(a, pt.budget, rule);
                    if (!tried.insert(ranks).second) continue;
                    const PcaModel model = pca_model(a, ranks, p.pca_params.fp16);
                    const QualityFigures f =
                        measure(img, pairs, r.peak, p.m1, p.m2, model.bytes(),
                                [&](uint32_t j, const float*, float* out) { model.rgb_image(j, out); });
                    if (!have || f.psnr_rgb > pt.figures.psnr_rgb) {
                        have = true;
                        pt.figures = f;
                        pt.model.transform = a.transform;
                        pt.model.allocation = rule;
                        pt.model.ranks = ranks;
                        pt.model.bytes = model.bytes();
                        pt.model.psnr_rgb = f.psnr_rgb;
                    }
                }
            }
            log("PCA at " + std::to_string(pt.budget) + " bytes: PSNR " + std::to_string(pt.figures.psnr_rgb) + " dB");
            r.pca.push_back(pt);
        }
        r.pca_seconds = now() - t0;
    }
    r.seconds = now() - t_all;
    return r;
}

}  // namespace btfz::engine
