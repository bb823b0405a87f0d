// btfz compare (issue 8's measuring stick, issue 14's seam score and colour error): figures of a
// decoded material against its source, and of the PCA baseline at the same bytes. Definitions in
// compare.hpp.
#include "btfz/engine/compare.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <cstring>
#include <exception>
#include <set>
#include <stdexcept>
#include <thread>

#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"

namespace btfz::engine {

namespace {

double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Monotonic key of a float: ascending keys are ascending values (negatives below positives).
uint32_t order_key(float f) {
    uint32_t b;
    std::memcpy(&b, &f, 4);
    return (b & 0x80000000u) ? ~b : (b | 0x80000000u);
}
float from_key(uint32_t k) {
    const uint32_t b = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
    float f;
    std::memcpy(&f, &b, 4);
    return f;
}

double db(double num, double den) {
    if (den <= 0) return std::numeric_limits<double>::infinity();
    return 10 * std::log10(num / den);
}

std::string dir_text(const Direction& d) {
    return "(theta " + std::to_string(d.theta) + ", phi " + std::to_string(d.phi) + ")";
}

void check_directions(const char* what, const std::vector<Direction>& a, const std::vector<Direction>& b,
                      const std::string& src_name) {
    if (a.size() != b.size())
        throw std::invalid_argument(src_name + " has " + std::to_string(a.size()) + " " + what +
                                    " directions, the .btfz " + std::to_string(b.size()) + " (different sampling)");
    // Directions go through float radians in every source and in the file; 1e-4 rad is far below
    // any real sampling step and far above rounding.
    for (size_t i = 0; i < a.size(); ++i) {
        const double dt = std::fabs(a[i].theta - b[i].theta);
        double dp = std::fabs(a[i].phi - b[i].phi);
        dp = std::min(dp, std::fabs(dp - 2 * M_PI));
        if (dt > 1e-4 || (dp > 1e-4 && a[i].theta > 1e-4))
            throw std::invalid_argument(src_name + ": " + what + " direction " + std::to_string(i) + " is " +
                                        dir_text(a[i]) + ", the .btfz has " + dir_text(b[i]) + " (different sampling)");
    }
}

}  // namespace

bool chromaticity_uv(const float rgb[3], double& u, double& v) {
    // sRGB / Rec. 709 primaries, D65 white (IEC 61966-2-1).
    const double r = rgb[0], g = rgb[1], b = rgb[2];
    const double X = 0.4124 * r + 0.3576 * g + 0.1805 * b;
    const double Y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    const double Z = 0.0193 * r + 0.1192 * g + 0.9505 * b;
    const double d = X + 15 * Y + 3 * Z;
    if (!(d > 0)) return false;
    u = 4 * X / d;
    v = 9 * Y / d;
    return true;
}

std::array<double, 3> lab_of_linear_rgb(const double rgb[3]) {
    const double r = rgb[0], g = rgb[1], b = rgb[2];
    const double X = 0.4124 * r + 0.3576 * g + 0.1805 * b;
    const double Y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    const double Z = 0.0193 * r + 0.1192 * g + 0.9505 * b;
    // The white: XYZ of RGB (1, 1, 1) by the same matrix.
    constexpr double Xn = 0.4124 + 0.3576 + 0.1805, Yn = 0.2126 + 0.7152 + 0.0722, Zn = 0.0193 + 0.1192 + 0.9505;
    auto f = [](double t) {
        constexpr double e = 6.0 / 29.0;
        return t > e * e * e ? std::cbrt(t) : t / (3 * e * e) + 4.0 / 29.0;
    };
    const double fx = f(X / Xn), fy = f(Y / Yn), fz = f(Z / Zn);
    return {116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)};
}

double ciede2000(const std::array<double, 3>& lab1, const std::array<double, 3>& lab2, bool chroma_only) {
    // Sharma, Wu and Dalal (2005), equations 1-21, with kL = kC = kH = 1; angles in degrees.
    constexpr double deg = M_PI / 180, p25_7 = 6103515625.0;  // 25^7
    const double L1 = lab1[0], a1 = lab1[1], b1 = lab1[2], L2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
    const double Cbar = (std::hypot(a1, b1) + std::hypot(a2, b2)) / 2, Cbar7 = std::pow(Cbar, 7);
    const double G = 0.5 * (1 - std::sqrt(Cbar7 / (Cbar7 + p25_7)));
    const double a1p = (1 + G) * a1, a2p = (1 + G) * a2;
    const double C1p = std::hypot(a1p, b1), C2p = std::hypot(a2p, b2);
    auto hue = [](double b, double a) {
        if (a == 0 && b == 0) return 0.0;
        const double h = std::atan2(b, a) / deg;
        return h < 0 ? h + 360 : h;
    };
    const double h1p = hue(b1, a1p), h2p = hue(b2, a2p);
    const double dLp = L2 - L1, dCp = C2p - C1p;
    double dhp = 0;
    if (C1p * C2p != 0) {
        dhp = h2p - h1p;
        if (dhp > 180) dhp -= 360;
        else if (dhp < -180) dhp += 360;
    }
    const double dHp = 2 * std::sqrt(C1p * C2p) * std::sin(dhp / 2 * deg);
    const double Lbarp = (L1 + L2) / 2, Cbarp = (C1p + C2p) / 2;
    double hbarp = h1p + h2p;
    if (C1p * C2p != 0) {
        if (std::fabs(h1p - h2p) <= 180) hbarp = (h1p + h2p) / 2;
        else if (h1p + h2p < 360) hbarp = (h1p + h2p + 360) / 2;
        else hbarp = (h1p + h2p - 360) / 2;
    }
    const double T = 1 - 0.17 * std::cos((hbarp - 30) * deg) + 0.24 * std::cos(2 * hbarp * deg) +
                     0.32 * std::cos((3 * hbarp + 6) * deg) - 0.20 * std::cos((4 * hbarp - 63) * deg);
    const double dtheta = 30 * std::exp(-((hbarp - 275) / 25) * ((hbarp - 275) / 25));
    const double Cbarp7 = std::pow(Cbarp, 7), RC = 2 * std::sqrt(Cbarp7 / (Cbarp7 + p25_7));
    const double l50 = (Lbarp - 50) * (Lbarp - 50);
    const double SL = 1 + 0.015 * l50 / std::sqrt(20 + l50), SC = 1 + 0.045 * Cbarp, SH = 1 + 0.015 * Cbarp * T;
    const double RT = -std::sin(2 * dtheta * deg) * RC;
    const double tl = chroma_only ? 0.0 : dLp / SL, tc = dCp / SC, th = dHp / SH;
    return std::sqrt(std::max(0.0, tl * tl + tc * tc + th * th + RT * tc * th));
}

std::vector<uint32_t> choose_pairs(uint32_t total, uint64_t n, uint64_t seed) {
    std::vector<uint32_t> all(total);
    for (uint32_t j = 0; j < total; ++j) all[j] = j;
    if (n == 0 || n >= total) return all;
    std::mt19937_64 rng(seed);
    for (uint64_t i = 0; i < n; ++i) {
        const uint64_t k = i + rng() % (total - i);  // bias below 2^-32 for any direction count
        std::swap(all[i], all[k]);
    }
    all.resize(n);
    std::sort(all.begin(), all.end());
    return all;
}

double source_percentile(const PairImages& img, const std::vector<uint32_t>& pairs, double q) {
    if (!(q > 0 && q <= 100)) throw std::invalid_argument("source_percentile: q outside (0, 100]");
    const uint64_t T = img.texels(), n = 3 * T * pairs.size();
    if (n == 0) throw std::invalid_argument("source_percentile: no pairs");
    // Nearest rank: the value at 1-based rank ceil(q n / 100). Two passes of a 16-bit radix histogram
    // of the order keys find it exactly with 2 x 65536 counters, whatever the source's size.
    const uint64_t rank = std::max<uint64_t>(1, uint64_t(std::ceil(q / 100.0 * double(n) - 1e-9)));
    std::vector<float> buf(3 * T);
    std::vector<uint64_t> hist(65536, 0);
    for (uint32_t j : pairs) {
        img.image(j, buf.data());
        for (float f : buf) ++hist[order_key(f) >> 16];
    }
    uint64_t below = 0;
    uint32_t hi = 0;
    while (below + hist[hi] < rank) below += hist[hi++];
    std::fill(hist.begin(), hist.end(), 0);
    for (uint32_t j : pairs) {
        img.image(j, buf.data());
        for (float f : buf) {
            const uint32_t k = order_key(f);
            if ((k >> 16) == hi) ++hist[k & 0xffffu];
        }
    }
    uint32_t lo = 0;
    while (below + hist[lo] < rank) below += hist[lo++];
    return from_key((hi << 16) | lo);
}

QualityFigures measure(const PairImages& img, const std::vector<uint32_t>& pairs, double peak, uint32_t m1,
                       uint32_t m2, uint64_t bytes, const PairDecoder& decode, std::vector<float>* heatmap,
                       const SeamBorders* borders) {
    const double t0 = now();
    const uint32_t W = img.width(), H = img.height();
    if (borders && (borders->x.size() + 1 != std::max<uint32_t>(W, 1) || borders->y.size() + 1 != std::max<uint32_t>(H, 1)))
        throw std::invalid_argument("measure: the seam borders do not match the " + std::to_string(W) + " x " +
                                    std::to_string(H) + " image");
    auto border_x = [&](uint32_t x) { return borders ? borders->x[x] != 0 : (x + 1) % m1 == 0; };
    auto border_y = [&](uint32_t y) { return borders ? borders->y[y] != 0 : (y + 1) % m2 == 0; };
    const uint64_t T = img.texels();
    const double delta = 1e-3 * peak, log_range = std::log((peak + delta) / delta);
    QualityFigures f;
    std::vector<float> S(3 * T), D(3 * T), cs(3 * T), cd(3 * T);
    double sse = 0, sse_log = 0, mre = 0, sig[3] = {0, 0, 0}, err[3] = {0, 0, 0};
    double border[2] = {0, 0}, inside[2] = {0, 0};  // [0] decoded, [1] source
    uint64_t border_n = 0, inside_n = 0;
    double colour_sum = 0, colour_wsum = 0, colour_w = 0, de_sum = 0, dec_sum = 0;
    std::vector<double> heat;
    if (heatmap) heat.assign(T, 0.0);
    f.colour_error_worst = -1;
    f.delta_e00_worst = -1;
    for (uint32_t j : pairs) {
        img.image(j, S.data());
        decode(j, S.data(), D.data());
        for (uint64_t i = 0; i < 3 * T; ++i) {
            double d = D[i];
            if (!std::isfinite(d)) {
                ++f.nonfinite;
                d = 0;
            }
            const double s = S[i], c = i / T;
            sig[size_t(c)] += s * s;
            err[size_t(c)] += (d - s) * (d - s);
            const double a = std::min(std::max(s, 0.0), peak), b = std::min(std::max(d, 0.0), peak);
            cs[i] = float(a);
            cd[i] = float(b);
            sse += (b - a) * (b - a);
            const double la = std::log(a + delta), lb = std::log(b + delta);
            sse_log += (lb - la) * (lb - la);
            mre += std::fabs(b - a) / (a + delta);
            if (heatmap) heat[i % T] += std::fabs(b - a);
        }
        // Seams: 4-neighbours in x and y, classified by whether a patch border lies between them.
        for (int which = 0; which < 2; ++which) {
            const std::vector<float>& I = which == 0 ? cd : cs;
            double bsum = 0, isum = 0;
            uint64_t bn = 0, in = 0;
            for (uint32_t c = 0; c < 3; ++c) {
                const float* p = &I[c * T];
                for (uint32_t y = 0; y < H; ++y)
                    for (uint32_t x = 0; x < W; ++x) {
                        const float v = p[uint64_t(y) * W + x];
                        if (x + 1 < W) {
                            const double dd = std::fabs(p[uint64_t(y) * W + x + 1] - v);
                            if (border_x(x)) bsum += dd, ++bn;
                            else isum += dd, ++in;
                        }
                        if (y + 1 < H) {
                            const double dd = std::fabs(p[uint64_t(y + 1) * W + x] - v);
                            if (border_y(y)) bsum += dd, ++bn;
                            else isum += dd, ++in;
                        }
                    }
            }
            border[which] += bsum;
            inside[which] += isum;
            if (which == 0) border_n += bn, inside_n += in;
        }
        // Chromaticity where both colours are bright enough to have one.
        double pair_sum = 0;
        uint64_t pair_n = 0;
        for (uint64_t t = 0; t < T; ++t) {
            const float a[3] = {cs[t], cs[T + t], cs[2 * T + t]}, b[3] = {cd[t], cd[T + t], cd[2 * T + t]};
            const double ya = 0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2];
            const double yb = 0.2126 * b[0] + 0.7152 * b[1] + 0.0722 * b[2];
            double ua, va, ub, vb;
            if (ya < 1e-3 * peak || yb < 1e-3 * peak || !chromaticity_uv(a, ua, va) || !chromaticity_uv(b, ub, vb))
                continue;
            const double duv = std::hypot(ub - ua, vb - va);
            pair_sum += duv;
            ++pair_n;
            colour_wsum += ya * duv;
            colour_w += ya;
        }
        // CIEDE2000 between the tone-mapped renders (white = peak) at every texel.
        double pair_de = 0;
        for (uint64_t t = 0; t < T; ++t) {
            const double a[3] = {cs[t] / peak, cs[T + t] / peak, cs[2 * T + t] / peak};
            const double b[3] = {cd[t] / peak, cd[T + t] / peak, cd[2 * T + t] / peak};
            const std::array<double, 3> la = lab_of_linear_rgb(a), lb = lab_of_linear_rgb(b);
            pair_de += ciede2000(la, lb);
            dec_sum += ciede2000(la, lb, true);
        }
        de_sum += pair_de;
        if (T > 0 && pair_de / double(T) > f.delta_e00_worst) {
            f.delta_e00_worst = pair_de / double(T);
            f.de_worst_light = j % img.nL();
            f.de_worst_view = j / img.nL();
        }
        colour_sum += pair_sum;
        f.colour_samples += pair_n;
        if (pair_n > 0 && pair_sum / double(pair_n) > f.colour_error_worst) {
            f.colour_error_worst = pair_sum / double(pair_n);
            f.worst_light = j % img.nL();
            f.worst_view = j / img.nL();
        }
    }
    const double n = 3.0 * double(T) * double(pairs.size());
    const double nan = std::numeric_limits<double>::quiet_NaN();
    f.mse = sse / n;
    f.psnr_rgb = db(peak * peak, f.mse);
    f.psnr_log = db(log_range * log_range, sse_log / n);
    f.mre = mre / n;
    for (int c = 0; c < 3; ++c) f.snr[c] = db(sig[c], err[c]);
    f.bytes = bytes;
    f.bytes_per_texel = double(bytes) / double(T);
    f.latents_per_texel = f.bytes_per_texel / 2;
    if (border_n > 0 && inside_n > 0) {
        // An image flat inside its patches has infinite seams if it steps at a border, none (1)
        // if it is flat everywhere.
        auto ratio = [&](double b, double i) {
            if (i > 0) return (b / double(border_n)) / (i / double(inside_n));
            return b > 0 ? std::numeric_limits<double>::infinity() : 1.0;
        };
        f.seam_decoded = ratio(border[0], inside[0]);
        f.seam_source = ratio(border[1], inside[1]);
        f.seam_score = f.seam_decoded - f.seam_source;
    } else {
        f.seam_decoded = f.seam_source = f.seam_score = nan;
    }
    if (f.colour_samples > 0) {
        f.colour_error = colour_sum / double(f.colour_samples);
        f.colour_error_weighted = colour_wsum / colour_w;
    } else {
        f.colour_error = f.colour_error_worst = f.colour_error_weighted = nan;
    }
    const double samples = double(T) * double(pairs.size());
    if (samples > 0) {
        f.delta_e00 = de_sum / samples;
        f.delta_e00_chroma = dec_sum / samples;
    } else {
        f.delta_e00 = f.delta_e00_chroma = f.delta_e00_worst = nan;
    }
    if (heatmap) {
        heatmap->resize(T);
        for (uint64_t t = 0; t < T; ++t) (*heatmap)[t] = float(heat[t] / (3.0 * double(pairs.size())));
    }
    f.seconds = now() - t0;
    return f;
}

QualityFigures measure_material(const PairImages& img, const std::vector<uint32_t>& pairs, double peak,
                                const Material& m, const Evaluator& ev, uint64_t bytes, uint32_t threads_wanted,
                                std::vector<float>* heatmap) {
    if (!ev.has_rgb()) throw std::runtime_error("measuring a material in RGB needs its channels Y, U and V (or R, G, B)");
    const uint32_t W = m.width, H = m.height, nL = uint32_t(m.lights.size());
    if (img.width() != W || img.height() != H || img.nL() != nL || img.nV() != m.views.size())
        throw std::invalid_argument("measure_material: the material and the source images differ in shape");
    const uint64_t T = img.texels();
    const uint32_t threads = std::min(H, threads_wanted ? threads_wanted : std::max(1u, std::thread::hardware_concurrency()));
    return measure(
        img, pairs, peak, m.m1, m.m2, bytes,
        [&](uint32_t j, const float*, float* out) {
            // The Evaluator only reads, so rows can be decoded on several threads; each value is
            // the same whatever the split.
            const uint32_t l = j % nL, v = j / nL;
            auto rows = [&](uint32_t y0, uint32_t y1) {
                for (uint32_t y = y0; y < y1; ++y)
                    for (uint32_t x = 0; x < W; ++x) {
                        float c[3];
                        ev.rgb(x, y, l, v, c);
                        const uint64_t t = uint64_t(y) * W + x;
                        for (int i = 0; i < 3; ++i) out[i * T + t] = c[i];
                    }
            };
            if (threads <= 1) return rows(0, H);
            std::vector<std::thread> pool;
            std::vector<std::exception_ptr> failed(threads);  // rethrown here, not terminate() there
            for (uint32_t i = 0; i < threads; ++i)
                pool.emplace_back([&, i] {
                    try {
                        rows(uint32_t(uint64_t(H) * i / threads), uint32_t(uint64_t(H) * (i + 1) / threads));
                    } catch (...) {
                        failed[i] = std::current_exception();
                    }
                });
            for (auto& th : pool) th.join();
            for (auto& e : failed)
                if (e) std::rethrow_exception(e);
        },
        heatmap);
}

CompareResult compare(const io::Source& src, const Material& m, const CompareParams& p) {
    const std::string name = src.describe();
    if (src.width() != m.width || src.height() != m.height)
        throw std::invalid_argument(name + " is " + std::to_string(src.width()) + " x " + std::to_string(src.height()) +
                                    " texels, the .btfz " + std::to_string(m.width) + " x " +
                                    std::to_string(m.height));
    check_directions("light", src.lights(), m.lights, name);
    check_directions("view", src.views(), m.views, name);
    if (m.m1 == 0 || m.m2 == 0) throw std::invalid_argument("the .btfz has a zero patch size");
    const Evaluator ev(m);
    if (!ev.has_rgb()) {
        std::string chans;
        for (const auto& c : m.channels) chans += std::string(chans.empty() ? "" : ", ") + c.name;
        throw std::runtime_error("the .btfz has channels " + chans + " only; comparing in RGB needs all three");
    }
    auto log = [&](const std::string& s) {
        if (p.log) p.log(s);
    };

    CompareResult r;
    r.width = m.width;
    r.height = m.height;
    r.nL = uint32_t(m.lights.size());
    r.nV = uint32_t(m.views.size());
    r.m1 = m.m1;
    r.m2 = m.m2;
    const uint64_t bytes = p.bytes ? p.bytes : write_material_memory(m).size();
    // The baseline's refusals come before any work.
    const uint64_t comp = 2 * (uint64_t(m.width) * m.height + r.nL * r.nV);
    uint64_t max_budget = bytes;
    if (p.baseline) {
        for (uint64_t b : p.baseline_sweep) max_budget = std::max(max_budget, b);
        pca_check_limits(uint64_t(m.width) * m.height, r.nL * r.nV, p.pca.limits, p.pca.transforms.size(),
                         max_budget / comp);
        for (uint64_t b : p.baseline_sweep) {
            if (b < comp)
                throw std::runtime_error("PCA baseline: a budget of " + std::to_string(b) +
                                         " bytes does not hold one component (" + std::to_string(comp) +
                                         " bytes: fp16 texel weights and angular basis)");
        }
        if (bytes < comp)
            throw std::runtime_error("PCA baseline: " + std::to_string(bytes) +
                                     " bytes do not hold one component (" + std::to_string(comp) +
                                     " bytes: fp16 texel weights and angular basis)");
    }
    PairImages img(src, p.cache_limit_bytes);
    r.pairs = choose_pairs(img.pairs(), p.pairs, p.seed);
    r.peak = source_percentile(img, r.pairs, 99.9);
    if (!(r.peak > 0))
        throw std::runtime_error(name + ": the 99.9th percentile of the source is " + std::to_string(r.peak) +
                                 " (a black source has no PSNR)");
    log("peak (99.9th percentile of the source) " + std::to_string(r.peak) + " over " +
        std::to_string(r.pairs.size()) + " pairs");

    const uint64_t T = img.texels();
    r.btfz = measure_material(img, r.pairs, r.peak, m, ev, bytes, p.threads, p.heatmap ? &r.heatmap : nullptr);
    log("btfz: PSNR " + std::to_string(r.btfz.psnr_rgb) + " dB (" + std::to_string(r.btfz.seconds) + " s)");

    if (p.baseline) {
        const double t0 = now();
        const uint64_t kmax = max_budget / comp;
        const auto analyses = pca_analyse(img, p.pca.transforms, uint32_t(std::min<uint64_t>(kmax, 1u << 30)), r.peak,
                                          p.pca.limits, &r.pca_timing);
        log("PCA analysis: Gram " + std::to_string(r.pca_timing.gram_seconds) + " s, eigen " +
            std::to_string(r.pca_timing.eigen_seconds) + " s, factors " + std::to_string(r.pca_timing.factor_seconds) +
            " s");
        // Every candidate (transform x allocation) at one budget; the best by psnr_rgb.
        auto best_at = [&](uint64_t budget, bool primary, QualityFigures& best, PcaCandidate& best_model) {
            bool have = false;
            std::vector<float> heat;
            for (const PcaAnalysis& a : analyses) {
                std::set<std::array<uint32_t, 3>> tried;
                for (PcaAllocation rule : p.pca.allocations) {
                    const auto ranks = pca_allocate(a, budget, rule);
                    if (!tried.insert(ranks).second) continue;  // same ranks as another rule: same model
                    const PcaModel model = pca_model(a, ranks, p.pca.fp16);
                    PcaCandidate c;
                    c.transform = a.transform;
                    c.allocation = rule;
                    c.ranks = ranks;
                    c.bytes = model.bytes();
                    for (int ch = 0; ch < 3; ++ch) c.discarded += a.ch[ch].discarded(ranks[ch]);
                    std::vector<float> chans(3 * T);
                    double own = 0;
                    const QualityFigures f = measure(
                        img, r.pairs, r.peak, m.m1, m.m2, model.bytes(),
                        [&](uint32_t j, const float* s, float* out) {
                            model.rgb_image(j, out, chans.data());
                            for (uint64_t t = 0; t < T; ++t) {
                                const float rgb[3] = {s[t], s[T + t], s[2 * T + t]};
                                float v[3];
                                pca_forward(a.transform, rgb, v);
                                for (int ch = 0; ch < 3; ++ch) {
                                    const double d = double(chans[ch * T + t]) - v[ch];
                                    own += d * d;
                                }
                            }
                        },
                        primary && p.heatmap ? &heat : nullptr);
                    c.own_error = own;
                    c.psnr_rgb = f.psnr_rgb;
                    log(std::string("PCA at ") + std::to_string(budget) + " bytes, " + pca_transform_name(a.transform) +
                        " " + pca_allocation_name(rule) + " ranks " + std::to_string(ranks[0]) + "," +
                        std::to_string(ranks[1]) + "," + std::to_string(ranks[2]) + ": PSNR " +
                        std::to_string(f.psnr_rgb) + " dB");
                    if (!have || f.psnr_rgb > best.psnr_rgb) {
                        have = true;
                        best = f;
                        best_model = c;
                        if (primary && p.heatmap) r.heatmap_baseline = heat;
                    }
                    if (primary) r.candidates.push_back(c);
                }
            }
        };
        best_at(bytes, true, r.baseline, r.baseline_model);
        r.has_baseline = true;
        for (uint64_t b : p.baseline_sweep) {
            CompareResult::SweepPoint sp;
            sp.budget = b;
            best_at(b, false, sp.figures, sp.model);
            r.sweep.push_back(sp);
        }
        r.pca_seconds = now() - t0;
    }
    r.source_reads = img.source_reads();
    return r;
}

}  // namespace btfz::engine
