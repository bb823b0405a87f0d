// Pre-processing of the reference implementation (SparseBTF supplement; spec section 8.2): log, RGB -> YUV, per-angle
// normalisation with statistics from one streaming pass, and the patch stream built on it.
#include "btfz/io/preprocess.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "btfz/colour.hpp"

namespace btfz::io {
namespace {
// Side of the square texel blocks read at once so one block of all pairs stays near 32 MB.
uint32_t block_side(uint64_t pairs) {
    const double side = std::sqrt(32.0 * 1024 * 1024 / (12.0 * double(pairs)));
    return uint32_t(std::clamp(side, 1.0, 64.0));
}
}  // namespace

namespace {
// The reference's rounded forward constants (colour.hpp rgb_to_yuv) are not the exact inverse of its
// rounded inverse constants (yuv_to_rgb, used by every decoder): the round trip is off by ~3e-5. Our
// encoder therefore uses the exact inverse of the decoders' matrix, so decoding undoes it to float
// precision; the two forward matrices differ by less than 3e-5 per coefficient.
struct ExactYuv {
    double m[3][3];
    ExactYuv() {
        double d[3][3];
        for (int c = 0; c < 3; ++c) {
            float e[3] = {0, 0, 0}, rgb[3];
            e[c] = 1;
            yuv_to_rgb(e, rgb);
            for (int r = 0; r < 3; ++r) d[r][c] = rgb[r];
        }
        const double det = d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1]) -
                           d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0]) +
                           d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) {
                const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
                m[r][c] = (d[r1][c1] * d[r2][c2] - d[r1][c2] * d[r2][c1]) / det;
            }
    }
};
const ExactYuv kYuv;
}  // namespace

void forward_sample(const Preprocess& pre, uint32_t j, const float rgb[3], float c[3]) {
    if (pre.yuv && pre.ratio_chroma) {
        double yuv[3];
        for (int i = 0; i < 3; ++i) yuv[i] = kYuv.m[i][0] * rgb[0] + kYuv.m[i][1] * rgb[1] + kYuv.m[i][2] * rgb[2];
        // The decoder computes d in float from c[0]; the encoder's d is the same to rounding.
        const double d = yuv[0] + double(pre.log_epsilon);
        c[0] = float(pre.log ? std::log(d) : yuv[0]);
        c[1] = float(yuv[1] / d);
        c[2] = float(yuv[2] / d);
        for (int i = 0; i < 3; ++i) c[i] = normalize(pre, j, c[i]);
        return;
    }
    double t[3] = {rgb[0], rgb[1], rgb[2]};
    if (pre.log)
        for (double& x : t) x = std::log(x + double(pre.log_epsilon));
    for (int i = 0; i < 3; ++i)
        c[i] = pre.yuv ? float(kYuv.m[i][0] * t[0] + kYuv.m[i][1] * t[1] + kYuv.m[i][2] * t[2]) : float(t[i]);
    for (int i = 0; i < 3; ++i) c[i] = normalize(pre, j, c[i]);
}

void inverse_sample(const Preprocess& pre, uint32_t j, const float c[3], float rgb[3]) {
    const float d[3] = {denormalize(pre, j, c[0]), denormalize(pre, j, c[1]), denormalize(pre, j, c[2])};
    log_channels_to_rgb(pre, d, rgb);
}

namespace {
template <class F>
void per_sample(uint32_t nL, uint32_t nV, uint64_t n, float* block, F&& f) {
    const uint64_t stride = uint64_t(nL) * nV * n;  // between channel blocks
    for (uint32_t v = 0; v < nV; ++v)
        for (uint32_t l = 0; l < nL; ++l) {
            const uint32_t j = l + nL * v;
            float* p = block + (uint64_t(v) * nL + l) * n;
            for (uint64_t t = 0; t < n; ++t) {
                float in[3] = {p[t], p[t + stride], p[t + 2 * stride]}, o[3];
                f(j, in, o);
                p[t] = o[0]; p[t + stride] = o[1]; p[t + 2 * stride] = o[2];
            }
        }
}
}  // namespace

void forward(const Preprocess& pre, uint32_t nL, uint32_t nV, uint64_t n, float* block) {
    per_sample(nL, nV, n, block, [&](uint32_t j, const float* i, float* o) { forward_sample(pre, j, i, o); });
}

void inverse(const Preprocess& pre, uint32_t nL, uint32_t nV, uint64_t n, float* block) {
    per_sample(nL, nV, n, block, [&](uint32_t j, const float* i, float* o) { inverse_sample(pre, j, i, o); });
}

Preprocess compute_statistics(const Source& src, const PreprocessOptions& opt) {
    Preprocess pre;
    pre.log = opt.log;
    pre.log_epsilon = opt.log_epsilon;
    pre.yuv = opt.yuv;
    pre.ratio_chroma = opt.ratio_chroma;
    if (pre.ratio_chroma && !pre.yuv) throw std::invalid_argument("ratio chroma needs the YUV transform");
    if (pre.ratio_chroma && !(pre.log_epsilon > 0)) throw std::invalid_argument("ratio chroma needs log_epsilon > 0");
    pre.normalize = false;  // statistics are of the values before normalisation
    if (!opt.normalize) return pre;

    const uint32_t W = src.width(), H = src.height();
    const uint32_t nL = uint32_t(src.lights().size()), nV = uint32_t(src.views().size());
    const uint64_t pairs = uint64_t(nL) * nV;
    std::vector<double> sum(pairs, 0.0), sum2(pairs, 0.0);
    const uint32_t B = block_side(pairs);
    std::vector<float> buf(size_t(3) * B * B * pairs);
    for (uint32_t by = 0; by < H; by += B)
        for (uint32_t bx = 0; bx < W; bx += B) {
            const uint32_t bw = std::min(B, W - bx), bh = std::min(B, H - by);
            const uint64_t n = uint64_t(bw) * bh;
            src.read_rgb(bx, by, bw, bh, buf.data());
            forward(pre, nL, nV, n, buf.data());
            for (uint64_t j = 0; j < pairs; ++j)
                for (int c = 0; c < 3; ++c) {
                    const float* p = buf.data() + (c * pairs + j) * n;
                    double s = 0, s2 = 0;
                    for (uint64_t t = 0; t < n; ++t) { s += p[t]; s2 += double(p[t]) * p[t]; }
                    sum[j] += s;
                    sum2[j] += s2;
                }
        }
    // One mean and one (population) standard deviation per pair over all texels and the three channels.
    const double count = 3.0 * double(W) * double(H);
    pre.normalize = true;
    pre.mean.resize(pairs);
    pre.stddev.resize(pairs);
    for (uint64_t j = 0; j < pairs; ++j) {
        const double m = sum[j] / count;
        const double var = std::max(0.0, sum2[j] / count - m * m);
        pre.mean[j] = float(m);
        // A constant slab (e.g. all black) has no spread; 1 keeps the transform invertible.
        pre.stddev[j] = var > 1e-24 ? float(std::sqrt(var)) : 1.f;
    }
    return pre;
}

PatchStream::PatchStream(const Source& src, const Preprocess& pre, uint32_t m1, uint32_t m2)
    : src_(src), pre_(pre), m1_(m1), m2_(m2) {
    if (m1 == 0 || m2 == 0) throw std::runtime_error("patch size must be at least 1 x 1");
    const uint64_t pairs = uint64_t(src.lights().size()) * src.views().size();
    if (pre.normalize && (pre.mean.size() != pairs || pre.stddev.size() != pairs))
        throw std::runtime_error(src.describe() + ": normalisation statistics do not match the source's " +
                                 std::to_string(pairs) + " light/view pairs");
}

uint32_t PatchStream::patch_count() const {
    return ((src_.width() + m1_ - 1) / m1_) * ((src_.height() + m2_ - 1) / m2_);
}

Shape PatchStream::shape() const {
    return Shape{m1_, m2_, uint32_t(src_.lights().size()), uint32_t(src_.views().size())};
}

void PatchStream::read(uint32_t first, uint32_t count, float* out_c0, float* out_c1, float* out_c2) const {
    if (uint64_t(first) + count > patch_count())
        throw std::runtime_error(src_.describe() + ": patches " + std::to_string(first) + ".." +
                                 std::to_string(uint64_t(first) + count) + " exceed the " +
                                 std::to_string(patch_count()) + " patches");
    const Shape s = shape();
    const uint64_t n = s.size();
    const uint32_t px_count = (src_.width() + m1_ - 1) / m1_;
    std::vector<float> buf(3 * n);
    float* outs[3] = {out_c0, out_c1, out_c2};
    for (uint32_t k = 0; k < count; ++k) {
        const uint32_t p = first + k, px = p % px_count, py = p / px_count;
        src_.read_rgb(int64_t(px) * m1_, int64_t(py) * m2_, m1_, m2_, buf.data());
        forward(pre_, s.nL, s.nV, uint64_t(m1_) * m2_, buf.data());
        // The read_rgb layout of an m1 x m2 block per channel is exactly the Shape index order.
        for (int c = 0; c < 3; ++c)
            if (outs[c]) std::copy(buf.begin() + c * n, buf.begin() + (c + 1) * n, outs[c] + uint64_t(k) * n);
    }
}

}  // namespace btfz::io
