// The classic baseline btfz is measured against (issue 8): a per-channel PCA / truncated SVD of the
// whole BTF, texel x (light, view) pair, in one of three colour transforms, with fp16 factors. This
// is the factorisation Bonn's DFMF files store (a channel value is sum_k U[pair, k] SxV[texel, k]).
//
// For one channel let A be the texels x pairs matrix of transformed values (pair j = l + nL * v,
// texel t = x + width * y; no mean is removed, like DFMF). The rank-k truncation of its SVD is the
// best rank-k approximation in the Frobenius norm (Eckart-Young), and its squared error is the sum
// of the discarded eigenvalues of A^T A (equivalently A A^T). btfz forms the smaller of the two
// Gram matrices, streamed from the source in double (OpenBLAS dsyrk), decomposes it with Eigen's
// SelfAdjointEigenSolver, and gets the other factor by a second streaming pass.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "btfz/io/source.hpp"

namespace btfz::engine {

// Colour transforms of the baseline, applied per sample to linear RGB; negative RGB counts as 0 in
// the two logarithmic ones (eps = 1e-5, the log offset btfz's own pre-processing uses).
enum class PcaTransform : uint8_t {
    LinearRgb = 0,    // R, G, B as they are
    LogYRatioUV = 1,  // ln(Y + eps), U / (Y + eps), V / (Y + eps) of BT.601 YUV (Bonn DFMF colour model 11)
    YuvOfLogRgb = 2,  // BT.601 YUV of ln(RGB + eps): btfz's own transform, without the normalisation
};
const char* pca_transform_name(PcaTransform t);  // "rgb", "logY-U/Y-V/Y", "yuv-of-logRGB"
void pca_forward(PcaTransform t, const float rgb[3], float c[3]);
void pca_inverse(PcaTransform t, const float c[3], float rgb[3]);

// How the components are shared among the three channels of one transform for a byte budget.
enum class PcaAllocation : uint8_t {
    Weighted = 0,    // greedy on eigenvalue x the channel's linear-RGB sensitivity (rgb_weight) per byte
    Eigenvalue = 1,  // greedy on the eigenvalues alone per byte (the transform space's own error)
    Equal = 2,       // the same rank in every channel (remainder to Y, then U)
};
const char* pca_allocation_name(PcaAllocation a);  // "weighted", "eigenvalue", "equal"

// The images of a source, one (light, view) pair at a time, in Source::read_image's layout
// (out[(c * height + y) * width + x]). Every value read is checked to be finite (std::runtime_error
// naming the texel, pair and channel). Images are kept after their first read while they fit
// cache_limit_bytes, so later passes over the same pairs cost no source reads; caching() says that
// the whole source (3 x texels x pairs floats) fits, so that every pass reads from memory.
class PairImages {
public:
    PairImages(const io::Source& src, uint64_t cache_limit_bytes);
    const io::Source& source() const { return src_; }
    uint32_t width() const { return w_; }
    uint32_t height() const { return h_; }
    uint64_t texels() const { return uint64_t(w_) * h_; }
    uint32_t nL() const { return nL_; }
    uint32_t nV() const { return nV_; }
    uint32_t pairs() const { return nL_ * nV_; }
    bool caching() const { return caching_; }

    // out holds 3 * texels() floats.
    void image(uint32_t j, float* out) const;
    // Rows [y0, y0 + rows) at every pair, out[(c * pairs() + j) * (rows * width) + (y - y0) * width + x]
    // (Source::read_rgb's layout for a block of whole rows). From the cache once every pair is in it.
    void rows(uint32_t y0, uint32_t rows, float* out) const;
    // Reads every pair into the cache (no-op when not caching or done).
    void load_all() const;
    uint64_t source_reads() const { return reads_; }  // images and row blocks read from the source

private:
    void check(const float* v, uint64_t n, uint32_t j_or_none, uint32_t y0, uint32_t rows) const;
    const io::Source& src_;
    uint32_t w_, h_, nL_, nV_;
    bool caching_;
    uint64_t limit_ = 0;
    mutable std::vector<std::vector<float>> cache_;  // per pair, empty until read (or beyond the limit)
    mutable uint64_t cached_ = 0, reads_ = 0;
};

// Memory the analysis may use for Gram matrices and the eigen-solvers' copies (the source cache is
// counted separately, by PairImages). A Gram matrix of n x n doubles takes 8 n^2 bytes; each solver
// running at once needs one more n x n. pca_analyse refuses, naming sizes, when even one Gram and
// one solver's copy exceed it, or the factors of every channel (4 (texels + pairs) bytes per
// component) do, and otherwise accumulates as many Gram matrices per source pass as fit.
struct PcaLimits {
    uint64_t memory_limit_bytes = uint64_t(3) << 30;  // 3 GiB
    uint32_t threads = 0;  // eigen-decompositions at once (each one more n x n); 0: all cores
};

// Throws the refusal pca_analyse would give for a source of this size and this many transforms
// and components per channel, before any work.
void pca_check_limits(uint64_t texels, uint32_t pairs, const PcaLimits& limits, size_t transforms = 0,
                      uint64_t max_components = 0);

// One channel of one transform after analysis: every eigenvalue, and the factors of the leading
// `rank` components in full precision (A ~ texel * angular^T, both column-major).
struct PcaChannelBasis {
    std::vector<double> eigenvalues;  // all of them, descending, clamped at 0
    double energy = 0;                // ||A||_F^2 summed directly from the source
    double rgb_weight = 1;            // mean over samples of |d rgb / d c|^2 (rows at or above peak: 0)
    uint32_t rank = 0;                // components with factors below
    std::vector<float> texel;         // texels x rank
    std::vector<float> angular;       // pairs x rank
    // Sum of the eigenvalues beyond the first k: the squared error of the rank-k truncation.
    double discarded(uint32_t k) const;
};

struct PcaAnalysis {
    PcaTransform transform = PcaTransform::LinearRgb;
    uint64_t texels = 0;
    uint32_t pairs = 0;
    bool gram_over_pairs = true;  // pairs x pairs Gram (else texels x texels)
    std::array<PcaChannelBasis, 3> ch;
    uint64_t component_bytes() const { return 2 * (texels + pairs); }  // fp16 texel weights + basis
};

struct PcaTiming {
    double gram_seconds = 0, eigen_seconds = 0, factor_seconds = 0;
    uint32_t source_passes = 0;
};

// Analyses the source in each transform, keeping factors for up to max_components per channel
// (capped at the Gram size). peak: rgb_weight ignores samples at or above it (their error is clipped
// away by the PSNR of compare.hpp); pass +infinity to weight all. Throws std::runtime_error when the
// limit is too small or the source is empty.
std::vector<PcaAnalysis> pca_analyse(const PairImages& images, const std::vector<PcaTransform>& transforms,
                                     uint32_t max_components, double peak, const PcaLimits& limits = {},
                                     PcaTiming* timing = nullptr);

// Ranks per channel whose fp16 factors fit in `bytes` (each component costs component_bytes()),
// chosen by the allocation rule; capped at each channel's analysed rank.
std::array<uint32_t, 3> pca_allocate(const PcaAnalysis& a, uint64_t bytes, PcaAllocation rule);

// A truncated model: factors of the chosen ranks, rounded to fp16 (as a file would store them) or
// kept in float (fp16 = false, for checking the error against the discarded eigenvalues).
struct PcaModel {
    PcaTransform transform = PcaTransform::LinearRgb;
    uint64_t texels = 0;
    uint32_t pairs = 0;
    std::array<uint32_t, 3> ranks{};
    std::array<std::vector<float>, 3> texel, angular;  // texels x rank, pairs x rank, column-major
    uint64_t bytes() const { return 2 * (texels + pairs) * (uint64_t(ranks[0]) + ranks[1] + ranks[2]); }
    // Channel values of pair j in the transform space: out[c * texels + t].
    void channels(uint32_t j, float* out) const;
    // Linear RGB of pair j in read_image's layout; `channels_out` (optional) receives channels().
    void rgb_image(uint32_t j, float* out, float* channels_out = nullptr) const;
};

// Each component is scaled so its texel and angular factors have the same largest magnitude before
// rounding (the product is unchanged; it keeps both away from fp16's subnormal and overflow ranges).
PcaModel pca_model(const PcaAnalysis& a, const std::array<uint32_t, 3>& ranks, bool fp16 = true);

}  // namespace btfz::engine
