// btfz compare: the measuring stick of issue 8 (quality per byte against the source, beside the
// PCA baseline of pca.hpp at the same bytes) with issue 14's seam score and colour error.
// Decoding uses the format library's CPU Evaluator, so no Vulkan device is needed.
//
// Definitions (the same for the .btfz and the baseline). Let S be the source and D the decoded
// linear RGB over the evaluated set: every texel at every evaluated (light, view) pair, channels
// R, G, B; n = 3 x texels x pairs values.
//   peak       the 99.9th percentile of the source values, nearest rank: the value at rank
//              ceil(0.999 n) of the n values of S sorted ascending (exact, by two radix passes).
//   clip(x)    min(max(x, 0), peak); a non-finite decoded value counts as 0 (and is counted).
//   psnr_rgb   10 log10(peak^2 / MSE), MSE = mean of (clip(D) - clip(S))^2.
//   psnr_log   the same on L(x) = ln(clip(x) + delta), delta = 1e-3 peak, with the range
//              L(peak) - L(0) = ln(1001) in place of the peak.
//   mre        mean of |clip(D) - clip(S)| / (clip(S) + delta).
//   snr[c]     10 log10(sum S_c^2 / sum (D_c - S_c)^2) per channel R, G, B, unclipped.
//   seam_score for an image I: mean of |I(a) - I(b)| (clipped, over R, G, B) over neighbouring
//              texels a, b (4-neighbourhood) on opposite sides of a patch border, divided by the
//              same mean over neighbours inside one patch, the sums taken over all evaluated pairs;
//              seam_score = that of D minus that of S (0: no seams beyond the material's own).
//              An image flat inside patches scores infinity if it steps at a border, else 1; the
//              score is NaN when the grid has no border or no interior (one patch, patches of 1).
//   colour     CIE u'v' of clip(RGB) read as linear Rec. 709 / sRGB primaries (D65): XYZ by the
//              sRGB matrix, u' = 4X / (X + 15Y + 3Z), v' = 9Y / (X + 15Y + 3Z). colour_error is the
//              mean Euclidean u'v' distance over samples whose luminance Y is at least 1e-3 peak in
//              both S and D (darker ones have no meaningful chromaticity); the worst pair is the
//              evaluated pair with the largest such mean.
//   colour_error_weighted  the same distances weighted by the source luminance Y of each sample,
//              sum Y |duv| / sum Y: the tint of what carries light. A dark texel's chromaticity
//              moves with tiny absolute errors (on a grey at Y = 1e-3 peak, an error of 1e-4 peak
//              in R alone moves u'v' by 0.005, above the 0.004 threshold), which the eye does not
//              see there.
//   delta_e00  CIEDE2000 (Sharma, Wu and Dalal 2005) between the tone-mapped renders of S and D:
//              each colour is clip(x) / peak (white = the peak), XYZ by the sRGB matrix, CIELAB
//              relative to the D65 white XYZ(1, 1, 1); the mean over every texel and pair, and the
//              worst pair's mean. delta_e00_chroma is the same formula without its lightness term
//              (only dC' and dH' and their rotation term): the colour part of the difference.
//              A difference of 1 is the usual just-noticeable difference for CIEDE2000.
//   bytes      the .btfz file's size, plus its fp16 dictionaries (2 bytes per element) when it names
//              an external ensemble file; bytes_per_texel = bytes / texels, latents = that / 2.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "btfz/engine/pca.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/io/source.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

struct QualityFigures {
    double psnr_rgb = 0, psnr_log = 0, mre = 0, mse = 0;
    std::array<double, 3> snr{};  // R, G, B
    uint64_t bytes = 0;
    double bytes_per_texel = 0, latents_per_texel = 0;
    double seam_score = 0, seam_decoded = 0, seam_source = 0;  // NaN when the grid has no borders or interior
    double colour_error = 0;       // mean u'v' distance (NaN when no sample is bright enough)
    double colour_error_worst = 0;  // mean of the worst pair
    uint32_t worst_light = 0, worst_view = 0;
    uint64_t colour_samples = 0;
    double colour_error_weighted = 0;  // luminance-weighted mean u'v' distance (NaN as colour_error)
    double delta_e00 = 0, delta_e00_chroma = 0;  // means over every texel and pair
    double delta_e00_worst = 0;        // the worst pair's mean delta_e00
    uint32_t de_worst_light = 0, de_worst_view = 0;
    uint64_t nonfinite = 0;        // decoded values that were NaN or infinite
    double seconds = 0;            // decoding and measuring
};

// One PCA candidate the baseline tried (transform x allocation), measured on the evaluated set.
struct PcaCandidate {
    PcaTransform transform = PcaTransform::LinearRgb;
    PcaAllocation allocation = PcaAllocation::Weighted;
    std::array<uint32_t, 3> ranks{};
    uint64_t bytes = 0;
    double psnr_rgb = 0;
    double own_error = 0;        // measured squared error in the transform space (all channels)
    double discarded = 0;        // sum of the discarded eigenvalues (the same before fp16 rounding)
};

struct PcaParams {
    std::vector<PcaTransform> transforms{PcaTransform::LinearRgb, PcaTransform::LogYRatioUV,
                                         PcaTransform::YuvOfLogRgb};
    std::vector<PcaAllocation> allocations{PcaAllocation::Weighted, PcaAllocation::Eigenvalue,
                                           PcaAllocation::Equal};
    bool fp16 = true;
    PcaLimits limits;
};

struct CompareParams {
    uint64_t pairs = 0;                 // 0: every sampled pair; N: N distinct pairs drawn with `seed`
    uint64_t seed = 1;
    uint64_t bytes = 0;                 // bytes to report for the material (see above); 0: the size
                                        // write_material_memory gives it (dictionaries embedded)
    bool baseline = false;              // also build and measure the PCA baseline at `bytes`
    std::vector<uint64_t> baseline_sweep;  // more budgets (bytes) for the baseline, from the same analysis
    PcaParams pca;
    uint64_t cache_limit_bytes = uint64_t(1) << 30;  // keep source images in memory up to this
    bool heatmap = false;               // per-texel mean |clip(D) - clip(S)| over pairs and channels
    uint32_t threads = 0;               // decoding the .btfz, rows split among threads; 0: all cores
    std::function<void(const std::string&)> log;  // progress lines (optional)
};

struct CompareResult {
    uint32_t width = 0, height = 0, nL = 0, nV = 0, m1 = 0, m2 = 0;
    std::vector<uint32_t> pairs;        // evaluated pairs j = l + nL * v, ascending
    double peak = 0;
    QualityFigures btfz;
    bool has_baseline = false;
    QualityFigures baseline;            // the best candidate by psnr_rgb
    PcaCandidate baseline_model;
    std::vector<PcaCandidate> candidates;
    struct SweepPoint {
        uint64_t budget = 0;
        QualityFigures figures;         // the best candidate at this budget
        PcaCandidate model;
    };
    std::vector<SweepPoint> sweep;      // one per CompareParams::baseline_sweep entry, in its order
    PcaTiming pca_timing;
    double pca_seconds = 0;             // the whole baseline: analysis and every candidate
    std::vector<float> heatmap, heatmap_baseline;  // width x height, row-major, when asked
    uint64_t source_reads = 0;
};

// Throws std::invalid_argument naming what differs when the source and material do not match
// (size, patch grid, direction counts or directions), and std::runtime_error for a material
// without Y, U and V (or R, G, B), a source with non-finite values, or a source whose peak is 0.
CompareResult compare(const io::Source& src, const Material& m, const CompareParams& p);

// The pieces compare() is made of, for other front ends and for tests.

// N distinct pairs out of `total` (all when N = 0 or N >= total), drawn by a partial Fisher-Yates
// shuffle with std::mt19937_64(seed), ascending.
std::vector<uint32_t> choose_pairs(uint32_t total, uint64_t n, uint64_t seed);

// The nearest-rank q-th percentile (0 < q <= 100) of the source values at the given pairs.
double source_percentile(const PairImages& images, const std::vector<uint32_t>& pairs, double q);

// Decodes pair j into out (read_image layout), given the source image of that pair.
using PairDecoder = std::function<void(uint32_t j, const float* source, float* out)>;

// Where the seam score looks for patch borders when patches are not a plain m1 x m2 grid (the
// ceiling's overlapping patches): x[i] != 0 when a border lies between columns i and i + 1
// (width - 1 entries), y[i] the same for rows (height - 1 entries).
struct SeamBorders {
    std::vector<uint8_t> x, y;
};

// The figures above for any decoder on the given pairs, patch grid m1 x m2 (for the seam score) and
// peak; `bytes` is copied into the figures. heatmap (optional) receives width x height values.
// borders (optional) replaces the m1 x m2 grid of the seam score.
QualityFigures measure(const PairImages& images, const std::vector<uint32_t>& pairs, double peak, uint32_t m1,
                       uint32_t m2, uint64_t bytes, const PairDecoder& decode, std::vector<float>* heatmap = nullptr,
                       const SeamBorders* borders = nullptr);

// The figures of a decoded material m (decoded by ev, an Evaluator of m, rows split among
// `threads` threads, 0: all cores) on the given pairs of `images` (the material's source), as
// compare() measures its .btfz: one PairImages can serve several materials of the same source.
QualityFigures measure_material(const PairImages& images, const std::vector<uint32_t>& pairs, double peak,
                                const Material& m, const Evaluator& ev, uint64_t bytes, uint32_t threads = 0,
                                std::vector<float>* heatmap = nullptr);

// CIE 1976 u'v' of linear Rec. 709 RGB; returns false when X + 15Y + 3Z is not positive.
bool chromaticity_uv(const float rgb[3], double& u, double& v);

// CIELAB (D65 white XYZ of RGB (1, 1, 1)) of linear Rec. 709 RGB in [0, 1].
std::array<double, 3> lab_of_linear_rgb(const double rgb[3]);

// CIEDE2000 colour difference (kL = kC = kH = 1) of two CIELAB colours; with `chroma_only` the
// lightness term (dL' / SL)^2 is left out.
double ciede2000(const std::array<double, 3>& lab1, const std::array<double, 3>& lab2, bool chroma_only = false);

}  // namespace btfz::engine
