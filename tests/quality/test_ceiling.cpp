// The ceiling benchmark of issue 13 (engine/ceiling.hpp) against a direct computation: a tiny
// material (4 x 2 texels, 2 x 2 patches, 3 x 3 directions) whose HOSVD (by Jacobi rotations here),
// coefficients, global top-n selection, fp16 rounding, decoding and PSNR are done by hand in double.
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <vector>

#include <catch2/catch.hpp>

#include "btfz/engine/ceiling.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "quality_fixture.hpp"

using namespace btfz;

namespace {

// W x H texels, nL = nV = 3, positive values with some structure (a lobe over pairs, texture).
class TinySource : public io::Source {
public:
    TinySource(uint32_t w, uint32_t h) : w_(w), h_(h) {
        for (int i = 0; i < 3; ++i) {
            lights_.push_back(Direction{0.2f + 0.3f * i, 0.5f * i});
            views_.push_back(Direction{0.1f + 0.35f * i, -0.7f * i});
        }
    }
    uint32_t width() const override { return w_; }
    uint32_t height() const override { return h_; }
    const std::vector<Direction>& lights() const override { return lights_; }
    const std::vector<Direction>& views() const override { return views_; }
    std::string describe() const override { return "tiny"; }
    static float value(uint32_t x, uint32_t y, uint32_t l, uint32_t v, int c) {
        uint32_t h = x * 73856093u ^ y * 19349663u ^ l * 83492791u ^ v * 2654435761u ^ uint32_t(c) * 40503u;
        h ^= h >> 13;
        h *= 0x5bd1e995u;
        h ^= h >> 15;
        const double u = (h & 0xffffu) / 65536.0;
        const double lobe = std::exp(-double((int(l) - int(v)) * (int(l) - int(v))));
        return float(0.05 + 0.1 * (c + 1) * (1 + x % 3) * 0.3 + 0.6 * lobe * (0.5 + 0.5 * u) + 0.1 * u);
    }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override {
        for (int c = 0; c < 3; ++c)
            for (uint32_t v = 0; v < 3; ++v)
                for (uint32_t l = 0; l < 3; ++l)
                    for (uint32_t ty = 0; ty < h; ++ty)
                        for (uint32_t tx = 0; tx < w; ++tx) {
                            const int64_t x = std::clamp<int64_t>(x0 + tx, 0, w_ - 1),
                                          y = std::clamp<int64_t>(y0 + ty, 0, h_ - 1);
                            out[(((c * 3 + v) * 3 + l) * h + ty) * w + tx] = value(uint32_t(x), uint32_t(y), l, v, c);
                        }
    }

private:
    uint32_t w_, h_;
    std::vector<Direction> lights_, views_;
};

// Eigenvectors (columns, descending eigenvalues) of a symmetric n x n matrix by cyclic Jacobi.
std::vector<double> jacobi(std::vector<double> a, int n) {
    std::vector<double> V(n * n, 0.0);
    for (int i = 0; i < n; ++i) V[i + n * i] = 1;
    for (int sweep = 0; sweep < 100; ++sweep) {
        double off = 0;
        for (int p = 0; p < n; ++p)
            for (int q = p + 1; q < n; ++q) off += a[p + n * q] * a[p + n * q];
        if (off < 1e-30) break;
        for (int p = 0; p < n; ++p)
            for (int q = p + 1; q < n; ++q) {
                const double apq = a[p + n * q];
                if (std::fabs(apq) < 1e-300) continue;
                const double theta = (a[q + n * q] - a[p + n * p]) / (2 * apq);
                const double t = (theta >= 0 ? 1 : -1) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
                const double c = 1 / std::sqrt(t * t + 1), s = t * c;
                for (int k = 0; k < n; ++k) {  // columns p, q
                    const double akp = a[k + n * p], akq = a[k + n * q];
                    a[k + n * p] = c * akp - s * akq;
                    a[k + n * q] = s * akp + c * akq;
                }
                for (int k = 0; k < n; ++k) {  // rows p, q
                    const double apk = a[p + n * k], aqk = a[q + n * k];
                    a[p + n * k] = c * apk - s * aqk;
                    a[q + n * k] = s * apk + c * aqk;
                }
                for (int k = 0; k < n; ++k) {
                    const double vkp = V[k + n * p], vkq = V[k + n * q];
                    V[k + n * p] = c * vkp - s * vkq;
                    V[k + n * q] = s * vkp + c * vkq;
                }
            }
    }
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int i, int j) { return a[i + n * i] > a[j + n * j]; });
    std::vector<double> E(n * n);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) E[i + n * j] = V[i + n * order[j]];
    return E;
}

// The direct computation: PSNR of the ceiling with n coefficients, for the separable (joint = false)
// or joint representation, working space log or linear; overlap o > 0: 2 x 2 patches at origins every
// 2 - o = 1 texel (the last at W - 2), blended with the header's window (here a = 1/2 where two
// patches cover a texel along an axis, 1 where one does).
double direct_psnr(const io::Source& src, bool log_space, bool joint, uint64_t n,
                   engine::CeilingWeighting wt = engine::CeilingWeighting::Channel, bool ratio = false,
                   int overlap = 0, unsigned drop_bits = 0, bool normalize = true,
                   double chroma_weight = 1) {
    const int W = int(src.width()), H = int(src.height()), m1 = 2, m2 = 2, nL = 3, nV = 3, A = 9;
    const int stride = overlap ? 1 : 2;
    const int px = (W - m1) / stride + 1, P = px * ((H - m2) / stride + 1), D = m1 * m2 * A;
    // Origins of patch p and each texel's blend weights per patch.
    auto x0 = [&](int p) { return (p % px) * stride; };
    auto y0 = [&](int p) { return (p / px) * stride; };
    auto axis_weight = [&](int x, int origin, int side, int n_tex) {
        if (x < origin || x >= origin + side) return 0.0;
        int cover = 0;
        for (int o2 = 0; o2 + side <= n_tex; o2 += stride) cover += (x >= o2 && x < o2 + side);
        return 1.0 / cover;
    };
    auto blend = [&](int p, int x, int y) { return axis_weight(x, x0(p), m1, W) * axis_weight(y, y0(p), m2, H); };
    io::PreprocessOptions opt;
    opt.log = log_space;
    opt.ratio_chroma = ratio;
    opt.normalize = normalize;
    const Preprocess pre = io::compute_statistics(src, opt);
    auto rgb_at = [&](int x, int y, int j, float rgb[3]) {
        for (int c = 0; c < 3; ++c) rgb[c] = TinySource::value(x, y, j % nL, j / nL, c);
    };
    // X[c][p][i1 + m1 (i2 + m2 j)]
    std::vector<double> X(3 * P * D);
    auto at = [&](int c, int p, int i) -> double& { return X[(c * P + p) * D + i]; };
    for (int p = 0; p < P; ++p)
        for (int j = 0; j < A; ++j)
            for (int i2 = 0; i2 < m2; ++i2)
                for (int i1 = 0; i1 < m1; ++i1) {
                    float rgb[3], cv[3];
                    rgb_at(x0(p) + i1, y0(p) + i2, j, rgb);
                    io::forward_sample(pre, j, rgb, cv);
                    for (int c = 0; c < 3; ++c) at(c, p, i1 + m1 * (i2 + m2 * j)) = cv[c];
                }
    // Mode of a flat index: separable (i1, i2, l, v), joint (i1, i2, j).
    const std::vector<int> dims = joint ? std::vector<int>{m1, m2, A} : std::vector<int>{m1, m2, nL, nV};
    auto split = [&](int i) {
        std::vector<int> k(dims.size());
        for (size_t d = 0; d < dims.size(); ++d) {
            k[d] = i % dims[d];
            i /= dims[d];
        }
        return k;
    };
    auto join = [&](const std::vector<int>& k) {
        int i = 0;
        for (size_t d = dims.size(); d-- > 0;) i = i * dims[d] + k[d];
        return i;
    };
    // Weights w_c (the header's definition).
    std::vector<float> all;
    for (int j = 0; j < A; ++j)
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                float rgb[3];
                rgb_at(x, y, j, rgb);
                for (float v : rgb) all.push_back(v);
            }
    std::vector<float> sorted = all;
    std::sort(sorted.begin(), sorted.end());
    const double peak = sorted[size_t(std::ceil(0.999 * sorted.size() - 1e-9)) - 1];
    const double M[3][3] = {{1., 0., 1.13983}, {1., -0.39465, -0.58060}, {1., 2.03211, 0.}};
    std::array<double, 3> w{0, 0, 0};
    std::vector<double> J2(3 * P * D, 0.0);  // per sample, the patches' layout
    for (int j = 0; j < A; ++j)
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                float rgb[3];
                rgb_at(x, y, j, rgb);
                std::array<double, 3> js{0, 0, 0};
                for (int i_out = 0; i_out < 3; ++i_out) {
                    if (!(rgb[i_out] < peak)) continue;
                    const double g = (normalize ? pre.stddev[j] : 1.0) * (log_space ? double(rgb[i_out]) + 1e-5 : 1.0);
                    for (int k = 0; k < 3; ++k) js[k] += g * M[i_out][k] * g * M[i_out][k];
                }
                for (int k = 0; k < 3; ++k) w[k] += js[k];
                for (int p = 0; p < P; ++p) {
                    const double a = blend(p, x, y);
                    if (a == 0) continue;
                    const int i = (x - x0(p)) + m1 * ((y - y0(p)) + m2 * j);
                    for (int k = 0; k < 3; ++k) J2[(k * P + p) * D + i] = (overlap ? a * a : 1.0) * js[k];
                }
            }
    for (double& x : w) x /= double(W) * H * A;
    w[1] *= chroma_weight;
    w[2] *= chroma_weight;
    if (overlap && wt != engine::CeilingWeighting::Coefficient)  // a^2 times w_c (channel) or 1 (none)
        for (int k = 0; k < 3; ++k)
            for (int q = 0; q < P * D; ++q) {
                const int p = q / D, i = q % D, i1 = i % m1, i2 = (i / m1) % m2;
                const double a = blend(p, x0(p) + i1, y0(p) + i2);
                J2[k * P * D + q] = a * a * (wt == engine::CeilingWeighting::Channel ? w[k] : 1.0);
            }

    std::vector<double> S(3 * P * D);
    std::array<std::vector<std::vector<double>>, 3> U;
    for (int c = 0; c < 3; ++c) {
        for (size_t d = 0; d < dims.size(); ++d) {
            const int n_d = dims[d];
            std::vector<double> G(n_d * n_d, 0.0);
            for (int p = 0; p < P; ++p)
                for (int i = 0; i < D; ++i)
                    for (int a = 0; a < n_d; ++a) {
                        auto k = split(i);
                        const int b = k[d];
                        k[d] = a;
                        G[a + n_d * b] += at(c, p, join(k)) * at(c, p, i);
                    }
            U[c].push_back(jacobi(G, n_d));
        }
        for (int p = 0; p < P; ++p)
            for (int o = 0; o < D; ++o) {  // s[o] = sum_i prod_d U_d[k_d(i), k_d(o)] X[i]
                const auto ko = split(o);
                double s = 0;
                for (int i = 0; i < D; ++i) {
                    const auto ki = split(i);
                    double f = at(c, p, i);
                    for (size_t d = 0; d < dims.size(); ++d) f *= U[c][d][ki[d] + dims[d] * ko[d]];
                    s += f;
                }
                S[(c * P + p) * D + o] = s;
            }
    }
    // Global top n by sqrt(w_c) |s|, ties to the lowest index.
    std::vector<int> idx(3 * P * D);
    std::iota(idx.begin(), idx.end(), 0);
    std::vector<double> keys(3 * P * D);
    for (int c = 0; c < 3; ++c)
        for (int p = 0; p < P; ++p)
            for (int o = 0; o < D; ++o) {
                const int q = (c * P + p) * D + o;
                double wo = wt == engine::CeilingWeighting::Channel ? w[c] : 1.0;
                if (wt == engine::CeilingWeighting::Coefficient || overlap) {  // sum_x J2(x) b_o(x)^2
                    wo = 0;
                    const auto ko = split(o);
                    for (int i = 0; i < D; ++i) {
                        const auto ki = split(i);
                        double b = 1;
                        for (size_t d = 0; d < dims.size(); ++d) b *= U[c][d][ki[d] + dims[d] * ko[d]];
                        wo += J2[(c * P + p) * D + i] * b * b;
                    }
                }
                keys[q] = std::sqrt(wo) * std::fabs(S[q]);
            }
    auto key = [&](int i) { return keys[i]; };
    std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return key(a) > key(b); });
    std::vector<double> core(3 * P * D, 0.0);
    for (uint64_t k = 0; k < std::min<uint64_t>(n, idx.size()); ++k)
        core[idx[k]] = half_to_float(float_to_half(float(S[idx[k]])));
    if (drop_bits) {  // spec 6.10: what a LAYQ reader decodes, per channel and patch (the format's rule)
        Material m;
        m.channels.resize(3);
        for (int c = 0; c < 3; ++c) {
            m.channels[c].counts.assign(P, 0);
            for (int p = 0; p < P; ++p)
                for (int o = 0; o < D; ++o)
                    if (core[(c * P + p) * D + o] != 0) {
                        ++m.channels[c].counts[p];
                        m.channels[c].locations.push_back(uint32_t(o));
                        m.channels[c].values.push_back(float_to_half(float(core[(c * P + p) * D + o])));
                    }
        }
        const Material q = quantise_values(m, drop_bits);
        std::fill(core.begin(), core.end(), 0.0);
        for (int c = 0; c < 3; ++c) {
            size_t first = 0;
            for (int p = 0; p < P; ++p) {
                for (size_t i = first; i < first + q.channels[c].counts[p]; ++i)
                    core[(c * P + p) * D + q.channels[c].locations[i]] = half_to_float(q.channels[c].values[i]);
                first += q.channels[c].counts[p];
            }
        }
    }
    // Decode every patch, blend per texel and measure.
    std::vector<double> R(3 * P * D, 0.0);
    for (int c = 0; c < 3; ++c)
        for (int p = 0; p < P; ++p)
            for (int i = 0; i < D; ++i) {
                const auto ki = split(i);
                double r = 0;
                for (int o = 0; o < D; ++o) {
                    const double s = core[(c * P + p) * D + o];
                    if (s == 0) continue;
                    const auto ko = split(o);
                    double f = s;
                    for (size_t d = 0; d < dims.size(); ++d) f *= U[c][d][ki[d] + dims[d] * ko[d]];
                    r += f;
                }
                R[(c * P + p) * D + i] = r;
            }
    double se = 0;
    uint64_t count = 0;
    for (int j = 0; j < A; ++j)
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
            float cv[3] = {0, 0, 0};
            for (int p = 0; p < P; ++p) {
                const double a = blend(p, x, y);
                if (a == 0) continue;
                const int i = (x - x0(p)) + m1 * ((y - y0(p)) + m2 * j);
                for (int c = 0; c < 3; ++c) cv[c] += float(a * R[(c * P + p) * D + i]);
            }
            float rgb[3], src_rgb[3];
            io::inverse_sample(pre, uint32_t(j), cv, rgb);
            rgb_at(x, y, j, src_rgb);
            for (int c = 0; c < 3; ++c) {
                const double a = std::clamp(double(src_rgb[c]), 0.0, peak), b = std::clamp(double(rgb[c]), 0.0, peak);
                se += (a - b) * (a - b);
                ++count;
            }
        }
    return 10 * std::log10(peak * peak / (se / double(count)));
}

const engine::CeilingSeries& series(const engine::CeilingResult& r, engine::CeilingRepresentation rep, bool log) {
    for (const auto& s : r.series)
        if (s.representation == rep && s.log == log) return s;
    FAIL("series missing");
    return r.series.front();
}

}  // namespace

TEST_CASE("ceiling: tiny material equals the direct computation", "[ceiling]") {
    const TinySource src(4, 2);
    engine::CeilingParams p;
    p.m1 = p.m2 = 2;
    p.latents.clear();
    p.counts = {5, 20, 60, 150};
    p.pca = false;
    const engine::CeilingResult r = engine::ceiling(src, p);
    REQUIRE(r.patches == 2);
    REQUIRE(r.overhead_bytes == 18);
    REQUIRE(r.series.size() == 4);
    for (bool log : {true, false})
        for (auto rep : {engine::CeilingRepresentation::Separable, engine::CeilingRepresentation::JointAngular}) {
            const auto& s = series(r, rep, log);
            CHECK(s.total_coefficients == 3 * 2 * 36);
            CHECK(s.dictionary_bytes_per_channel ==
                  (rep == engine::CeilingRepresentation::Separable ? 2u * (4 + 4 + 9 + 9) : 2u * (4 + 4 + 81)));
            REQUIRE(s.points.size() == 4);
            for (size_t i = 0; i < 4; ++i) {
                INFO((log ? "log " : "linear ") << engine::ceiling_representation_name(rep) << " n " << p.counts[i]);
                CHECK(s.points[i].coefficients == p.counts[i]);
                CHECK(s.points[i].bytes == 18 + 5 * p.counts[i]);
                const double direct =
                    direct_psnr(src, log, rep == engine::CeilingRepresentation::JointAngular, p.counts[i]);
                CHECK(s.points[i].psnr_rgb == Approx(direct).margin(0.01));
            }
        }
    // The other two rankings.
    for (auto wt : {engine::CeilingWeighting::None, engine::CeilingWeighting::Coefficient}) {
        p.weighting = wt;
        const engine::CeilingResult rw = engine::ceiling(src, p);
        for (const auto& s : rw.series)
            for (size_t i = 0; i < 4; ++i) {
                INFO(engine::ceiling_weighting_name(wt) << (s.log ? " log " : " linear ")
                                                        << engine::ceiling_representation_name(s.representation)
                                                        << " n " << p.counts[i]);
                CHECK(s.weighting == wt);
                CHECK(s.points[i].psnr_rgb ==
                      Approx(direct_psnr(src, s.log, s.representation == engine::CeilingRepresentation::JointAngular,
                                         p.counts[i], wt))
                          .margin(0.01));
            }
    }
    // Ratio chroma (issue 13's working space), unweighted ranking: the same direct computation in
    // the ratio space.
    p.weighting = engine::CeilingWeighting::None;
    p.ratio_chroma = true;
    const engine::CeilingResult rr = engine::ceiling(src, p);
    for (const auto& s : rr.series)
        for (size_t i = 0; i < 4; ++i) {
            INFO("ratio" << (s.log ? " log " : " linear ") << engine::ceiling_representation_name(s.representation)
                         << " n " << p.counts[i]);
            CHECK(s.points[i].psnr_rgb ==
                  Approx(direct_psnr(src, s.log, s.representation == engine::CeilingRepresentation::JointAngular,
                                     p.counts[i], engine::CeilingWeighting::None, true))
                      .margin(0.01));
        }
    // ... and it is a different space: some point differs from the YUV one.
    double most = 0;
    for (const auto& s : rr.series)
        for (size_t i = 0; i < 4; ++i)
            most = std::max(most, std::fabs(s.points[i].psnr_rgb -
                                            direct_psnr(src, s.log, s.representation == engine::CeilingRepresentation::JointAngular,
                                                        p.counts[i], engine::CeilingWeighting::None, false)));
    CHECK(most > 0.1);
    p.ratio_chroma = false;
    p.weighting = engine::CeilingWeighting::Channel;
    // Not normalised per pair (--no-normalize): the direct computation without the deviations, and a
    // different ranking from the normalised one at some point.
    p.normalize = false;
    const engine::CeilingResult rn = engine::ceiling(src, p);
    REQUIRE(rn.series.size() == 4);
    double apart = 0;
    for (const auto& s : rn.series)
        for (size_t i = 0; i < 4; ++i) {
            const bool joint = s.representation == engine::CeilingRepresentation::JointAngular;
            INFO("not normalised" << (s.log ? " log " : " linear ") << engine::ceiling_representation_name(s.representation)
                                  << " n " << p.counts[i]);
            const double direct = direct_psnr(src, s.log, joint, p.counts[i], engine::CeilingWeighting::Channel, false, 0, 0, false);
            CHECK(s.points[i].psnr_rgb == Approx(direct).margin(0.01));
            apart = std::max(apart, std::fabs(direct - direct_psnr(src, s.log, joint, p.counts[i])));
        }
    CHECK(apart > 0.1);
    p.normalize = true;
    // Every coefficient kept: only fp16 rounding is left.
    p.counts = {216};
    const engine::CeilingResult all = engine::ceiling(src, p);
    for (const auto& s : all.series) CHECK(s.points[0].psnr_rgb > 60);
}

// The tiny material's 2 x 2 patches, the linear space only, no PCA and no counted dictionaries.
static engine::CeilingParams linear_tiny_params() {
    engine::CeilingParams p;
    p.m1 = p.m2 = 2;
    p.pca = false;
    p.count_dictionaries = false;
    p.log_space = false;
    return p;
}

TEST_CASE("ceiling: a coefficient price and quantised values equal the direct computation", "[ceiling]") {
    const TinySource src(4, 2);
    engine::CeilingParams p = linear_tiny_params();
    // 8 texels: a budget of 2 x 8 x L bytes; 18 of them membership and counts.
    p.latents = {4, 7};
    p.coefficient_bytes = 1.25;
    p.value_drop_bits = 8;
    const engine::CeilingResult r = engine::ceiling(src, p);
    double most = 0;
    for (auto rep : {engine::CeilingRepresentation::Separable, engine::CeilingRepresentation::JointAngular}) {
        const auto& s = series(r, rep, false);
        REQUIRE(s.points.size() == 2);
        for (size_t i = 0; i < 2; ++i) {
            const uint64_t budget = 16 * p.latents[i], n = uint64_t(std::floor((budget - 18) / 1.25));
            INFO(engine::ceiling_representation_name(rep) << " " << p.latents[i] << " latents");
            CHECK(s.points[i].coefficients == n);
            CHECK(s.points[i].bytes == 18 + uint64_t(std::ceil(1.25 * n)));
            CHECK(s.points[i].bytes <= budget);
            const bool joint = rep == engine::CeilingRepresentation::JointAngular;
            const double q = direct_psnr(src, false, joint, n, engine::CeilingWeighting::Channel, false, 0, 8);
            CHECK(s.points[i].psnr_rgb == Approx(q).margin(0.01));
            // Dropping 8 of the 10 mantissa bits changes what is decoded (on so tiny a material the
            // rounding may land either way).
            most = std::max(most, std::fabs(q - direct_psnr(src, false, joint, n)));
        }
    }
    CHECK(most > 0.05);
    engine::CeilingParams bad = p;
    bad.coefficient_bytes = 0;
    CHECK_THROWS_WITH(engine::ceiling(src, bad), Catch::Contains("coefficient bytes"));
    bad = p;
    bad.value_drop_bits = 11;
    CHECK_THROWS_WITH(engine::ceiling(src, bad), Catch::Contains("drop bits 11"));
}

TEST_CASE("ceiling: a chroma weight moves coefficients to U and V as the direct computation does", "[ceiling]") {
    const TinySource src(4, 2);
    engine::CeilingParams p = linear_tiny_params();
    p.latents.clear();
    p.counts = {20, 60};
    const engine::CeilingResult plain = engine::ceiling(src, p);
    p.chroma_weight = 16;
    const engine::CeilingResult more = engine::ceiling(src, p);
    uint64_t moved = 0;
    for (auto rep : {engine::CeilingRepresentation::Separable, engine::CeilingRepresentation::JointAngular}) {
        const auto& a = series(plain, rep, false);
        const auto& b = series(more, rep, false);
        const bool joint = rep == engine::CeilingRepresentation::JointAngular;
        for (size_t i = 0; i < 2; ++i) {
            INFO(engine::ceiling_representation_name(rep) << " n " << p.counts[i]);
            CHECK(b.points[i].coefficients == p.counts[i]);
            const uint64_t ca = a.points[i].per_channel[1] + a.points[i].per_channel[2],
                           cb = b.points[i].per_channel[1] + b.points[i].per_channel[2];
            CHECK(cb >= ca);
            moved += cb - ca;
            CHECK(b.points[i].psnr_rgb ==
                  Approx(direct_psnr(src, false, joint, p.counts[i], engine::CeilingWeighting::Channel, false, 0, 0,
                                     true, 16))
                      .margin(0.01));
        }
    }
    CHECK(moved > 0);
    for (double w : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
        engine::CeilingParams bad = p;
        bad.chroma_weight = w;
        CHECK_THROWS_WITH(engine::ceiling(src, bad), Catch::Contains("chroma weight"));
    }
}

TEST_CASE("ceiling: the joint mode holds the separable one and more latents never lower PSNR", "[ceiling]") {
    const TinySource src(4, 2);
    engine::CeilingParams p;
    p.m1 = p.m2 = 2;
    p.latents.clear();
    p.counts = {10, 20, 40, 80, 120};
    p.pca = false;
    const engine::CeilingResult r = engine::ceiling(src, p);
    for (bool log : {true, false}) {
        const auto& a = series(r, engine::CeilingRepresentation::Separable, log);
        const auto& b = series(r, engine::CeilingRepresentation::JointAngular, log);
        for (size_t i = 0; i < p.counts.size(); ++i) {
            INFO((log ? "log" : "linear") << " n " << p.counts[i]);
            CHECK(b.points[i].psnr_rgb >= a.points[i].psnr_rgb - 1e-9);
            if (i) {
                CHECK(a.points[i].psnr_rgb >= a.points[i - 1].psnr_rgb);
                CHECK(b.points[i].psnr_rgb >= b.points[i - 1].psnr_rgb);
            }
        }
    }
    // Latent budgets on a synthetic preset, with the PCA baseline.
    const auto syn = io::open_source("synth:leather,size=30,sampling=small,seed=7");
    engine::CeilingParams q;
    q.latents = {2, 4, 8};
    const engine::CeilingResult s = engine::ceiling(*syn, q);
    REQUIRE(s.pca.size() == 3);
    for (size_t i = 1; i < 3; ++i) {
        CHECK(s.pca[i].figures.psnr_rgb >= s.pca[i - 1].figures.psnr_rgb);
        for (const auto& ser : s.series) {
            CHECK(ser.points[i].psnr_rgb >= ser.points[i - 1].psnr_rgb);
            CHECK(ser.points[i].bytes <= ser.points[i].budget);
            CHECK(ser.points[i].bytes + 5 > ser.points[i].budget);
        }
    }
    for (const auto& q2 : s.pca) CHECK(q2.model.bytes <= q2.budget);
    // All bytes counted: coefficients, membership and counts, and the bases truncated to the columns used.
    for (const auto& ser : s.series) {
        REQUIRE(ser.counted_points.size() == 3);
        const bool joint = ser.representation == engine::CeilingRepresentation::JointAngular;
        const std::array<uint64_t, 4> d = joint ? std::array<uint64_t, 4>{10, 10, 625, 0}
                                                : std::array<uint64_t, 4>{10, 10, 25, 25};
        for (size_t i = 0; i < 3; ++i) {
            const auto& pt = ser.counted_points[i];
            uint64_t dict = 0;
            for (int c = 0; c < 3; ++c)
                for (int k = 0; k < 4; ++k) {
                    CHECK(pt.used_columns[c][k] <= d[k]);
                    dict += 2 * d[k] * pt.used_columns[c][k];
                }
            CHECK(pt.dictionary_counted);
            CHECK(pt.truncated_dictionary_bytes == dict);
            CHECK(pt.bytes == s.overhead_bytes + 5 * pt.coefficients + dict);
            CHECK(pt.bytes <= pt.budget);
            CHECK(pt.coefficients <= ser.points[i].coefficients);
            CHECK(pt.truncated_dictionary_bytes <= ser.points[i].truncated_dictionary_bytes);
        }
    }
}

TEST_CASE("ceiling: bad parameters are refused naming what", "[ceiling]") {
    const TinySource src(4, 2);
    engine::CeilingParams p;
    p.m1 = 0;
    CHECK_THROWS_WITH(engine::ceiling(src, p), Catch::Contains("patch size"));
    p.m1 = 2;
    p.m2 = 2;
    p.latents = {1};
    p.pca = false;
    // 2 x 8 x 1 = 16 bytes < 18 bytes of membership and counts.
    CHECK_THROWS_WITH(engine::ceiling(src, p), Catch::Contains("membership and counts"));
}

TEST_CASE("ceiling: the PCA points are the baseline sweep of compare", "[ceiling]") {
    const TinySource src(4, 2);
    std::vector<std::vector<float>> rgb(9, std::vector<float>(3 * 8));
    for (uint32_t j = 0; j < 9; ++j) src.read_image(j % 3, j / 3, rgb[j].data());
    const Material m = btfz_quality::identity_material(4, 2, 2, 2, src.lights(), src.views(), rgb);
    engine::CeilingParams p;
    p.m1 = p.m2 = 2;
    p.latents = {3, 5, 8};  // 48, 80, 128 bytes: 1, 2 and 3 components of 34 bytes
    p.separable = p.joint = false;
    const engine::CeilingResult r = engine::ceiling(src, p);
    engine::CompareParams cp;
    cp.baseline = true;
    cp.baseline_sweep = {48, 80, 128};
    const engine::CompareResult c = engine::compare(src, m, cp);
    REQUIRE(r.pca.size() == 3);
    REQUIRE(c.sweep.size() == 3);
    CHECK(r.peak == c.peak);
    for (size_t i = 0; i < 3; ++i) {
        CHECK(r.pca[i].budget == c.sweep[i].budget);
        CHECK(r.pca[i].figures.psnr_rgb == c.sweep[i].figures.psnr_rgb);
        CHECK(r.pca[i].model.bytes == c.sweep[i].model.bytes);
        CHECK(r.pca[i].model.ranks == c.sweep[i].model.ranks);
    }
    CHECK(r.pca[0].model.bytes == 34);
}

TEST_CASE("ceiling: overlapping patches equal the direct computation of the blend", "[ceiling]") {
    // 4 x 2 texels, 2 x 2 patches, overlap 1: origins 0, 1, 2 in x and 0 in y, so 3 patches; the
    // texels in columns 1 and 2 blend two patches with a = 1/2 each: (1 + 2 + 2 + 1) / 4 taps.
    const TinySource src(4, 2);
    engine::CeilingParams p;
    p.m1 = p.m2 = 2;
    p.overlap = 1;
    p.latents.clear();
    p.counts = {5, 20, 60, 150};
    p.pca = false;
    const engine::CeilingResult r = engine::ceiling(src, p);
    CHECK(r.patches == 3);
    CHECK(r.overhead_bytes == 27);
    CHECK(r.stride_x == 1);
    CHECK(r.taps_per_texel == Approx(1.5));
    for (auto wt : {engine::CeilingWeighting::Channel, engine::CeilingWeighting::None,
                    engine::CeilingWeighting::Coefficient}) {
        p.weighting = wt;
        const engine::CeilingResult rw = engine::ceiling(src, p);
        REQUIRE(rw.series.size() == 4);
        for (const auto& s : rw.series)
            for (size_t i = 0; i < 4; ++i) {
                INFO(engine::ceiling_weighting_name(wt) << (s.log ? " log " : " linear ")
                                                        << engine::ceiling_representation_name(s.representation)
                                                        << " n " << p.counts[i]);
                CHECK(s.points[i].bytes == 27 + 5 * p.counts[i]);
                CHECK(std::isfinite(s.points[i].seam_score));
                CHECK(s.points[i].psnr_rgb ==
                      Approx(direct_psnr(src, s.log, s.representation == engine::CeilingRepresentation::JointAngular,
                                         p.counts[i], wt, false, 1))
                          .margin(0.01));
            }
    }
    // Every coefficient of the three patches kept: the blend is a partition of unity, so only fp16
    // rounding is left.
    p.weighting = engine::CeilingWeighting::Channel;
    p.counts = {3 * 3 * 36};
    for (const auto& s : engine::ceiling(src, p).series) CHECK(s.points[0].psnr_rgb > 60);
    // The overlap must leave each patch a middle, and the source must hold a whole patch.
    p.overlap = 2;
    CHECK_THROWS_WITH(engine::ceiling(src, p), Catch::Contains("more than half"));
    p.overlap = 1;
    p.m1 = p.m2 = 4;
    CHECK_THROWS_WITH(engine::ceiling(src, p), Catch::Contains("smaller than one 4 x 4 patch"));
}

TEST_CASE("ceiling: border-aware values lower the seam score at the same coefficients", "[ceiling]") {
    // Issue 14 (engine/border_refit.hpp): the same kept set, values refitted with the border texels
    // weighted; brushed metal's streaks give its patches seams.
    const auto src = io::open_source("synth:brushed_metal,size=40,sampling=rings:2,seed=7");
    engine::CeilingParams p;
    p.latents = {8};
    p.log_space = false;
    p.pca = false;
    p.count_dictionaries = false;
    p.coefficient_bytes = 1.1;
    const engine::CeilingResult plain = engine::ceiling(*src, p);
    p.border_refit = 3;
    const engine::CeilingResult refit = engine::ceiling(*src, p);
    REQUIRE(plain.series.size() == 2);
    REQUIRE(refit.series.size() == 2);
    for (size_t s = 0; s < 2; ++s) {
        const auto& a = plain.series[s].points[0];
        const auto& b = refit.series[s].points[0];
        INFO(engine::ceiling_representation_name(plain.series[s].representation)
             << ": seam score " << a.seam_score << " -> " << b.seam_score << ", PSNR " << a.psnr_rgb << " -> "
             << b.psnr_rgb);
        CHECK(b.coefficients == a.coefficients);
        CHECK(a.seam_score > 0.03);
        CHECK(b.seam_score < a.seam_score - 0.01);
        // Projections are the unweighted least squares: refitted values cost PSNR, a little.
        CHECK(b.psnr_rgb < a.psnr_rgb);
        CHECK(b.psnr_rgb > a.psnr_rgb - 1.0);
    }
    p.border_refit = -1;
    CHECK_THROWS_WITH(engine::ceiling(*src, p), Catch::Contains("border refit weight"));
    p.border_refit = 1;
    p.overlap = 2;
    CHECK_THROWS_WITH(engine::ceiling(*src, p), Catch::Contains("not overlapping patches"));
}
