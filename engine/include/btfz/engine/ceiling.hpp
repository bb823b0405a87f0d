// The representation ceiling of issue 13: what a single dictionary fitted to the material itself
// (its own HOSVD, a perfectly trained K = 1 ensemble) reaches with coefficients chosen globally,
// beside the PCA baseline of pca.hpp at the same bytes.
//
// For one working space (io::PreprocessOptions: btfz's log + YUV + per-pair normalisation, or the
// same without the log) and one channel, let X_p be the data point of patch p (io::PatchStream,
// Shape layout) seen as a tensor.
//   Separable (4D):  U1 (m1 x m1), U2 (m2 x m2), UL (nL x nL), UV (nV x nV), each the eigenvectors
//                    (descending eigenvalue) of sum_p X_p(k) X_p(k)^T, X_p(k) the mode-k unfolding;
//                    s_p = X_p x1 U1^T x2 U2^T x3 UL^T x4 UV^T.
//   Joint angular:   U1, U2 as above, UA (A x A, A = nL nV) the eigenvectors of the Gram of the
//                    3-mode unfolding over the (l, v) pairs j = l + nL v;
//                    s_p = X_p x1 U1^T x2 U2^T x3 UA^T.
// Global allocation: every coefficient of every patch and channel is ranked by sqrt(w) |s|, w its
// linear-RGB weight (CeilingWeighting), and the n largest are kept, ties broken by the lowest
// (channel, patch, index); values are rounded to fp16; the rest are zero. Decoding is the exact
// inverse (the bases are orthonormal), then io::inverse_sample to linear RGB.
//   w_c = mean over every sample (texel, pair) of sum_i (d rgb_i / d c)^2 over the RGB outputs i
//         whose source value is below the peak (the same rule as PcaChannelBasis::rgb_weight).
// Bytes (spec section 6.7, K = 1, dictionaries not counted): per channel P membership + 2 P count
// bytes, and 5 bytes (3 location + 2 fp16 value) per coefficient: a budget of B bytes keeps
// n = floor((B - 9 P) / 5) coefficients (capped at all of them). The dictionaries are reported
// separately: 2 (m1^2 + m2^2 + nL^2 + nV^2) bytes per channel separable, 2 (m1^2 + m2^2 + A^2) joint.
// PSNR: engine::measure over every pair (compare.hpp's definition, peak = the 99.9th percentile).
// Overlapping patches (issue 14, CeilingParams::overlap = o > 0): patch origins every s = m - o
// texels in x and y, the last one moved to width - m (height - m) so no patch leaves the image;
// each patch is fitted and coded as above, and a texel covered by several patches decodes to the
// blend sum_p a_p R_p in the working space, a_p = w_p / sum_q w_q with the separable window
// w(i) = min(1, (i + 1) / (o + 1), (m - i) / (o + 1)) per axis (a partition of unity where two
// patches overlap by exactly o). A coefficient's key is then sqrt(sum_x J2(x) a_p(x)^2 b(x)^2) |s|
// (J2 = w_c for the channel weighting, 1 for none): the blend scales each patch's error by a_p.
// The seam score looks at every patch edge (SeamBorders), and taps_per_texel is the mean number
// of patches a texel blends: the decoder's cost per texel is taps x terms.
// The PCA points are compare()'s baseline sweep: the best of every transform x allocation of
// CompareParams::pca at each budget, so they equal `btfz compare --baseline pca --baseline-bytes`.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "btfz/engine/compare.hpp"
#include "btfz/io/source.hpp"

namespace btfz::engine {

enum class CeilingRepresentation : uint8_t { Separable = 0, JointAngular = 1 };
const char* ceiling_representation_name(CeilingRepresentation r);  // "separable", "joint"

// How coefficients are ranked for the global allocation (the key is sqrt(weight) |s|).
enum class CeilingWeighting : uint8_t {
    None = 0,         // |s| in the normalised working space
    Channel = 1,      // w_c, the channel's mean linear-RGB sensitivity (below)
    Coefficient = 2,  // the linearised linear-RGB energy of the coefficient's own basis function:
                      // sum over its patch's samples x of J2_c(x) b_o(x)^2, J2_c(x) the sample's
                      // sum_i (d rgb_i / d c)^2 (outputs at or above the peak and texels outside the
                      // image: 0); b_o(x)^2 factors over the modes, so this is J2 transformed by the
                      // elementwise squares of the U^T
};
const char* ceiling_weighting_name(CeilingWeighting w);  // "none", "channel", "coefficient"

struct CeilingParams {
    uint32_t m1 = 10, m2 = 10;
    std::vector<uint32_t> latents{8, 16, 32, 64};  // budgets: 2 x texels x L bytes each
    std::vector<uint64_t> counts;  // more points at exactly these coefficient counts (no budget; for tests)
    bool log_space = true, linear_space = true;
    bool ratio_chroma = false;     // both spaces with ratio chroma (Preprocess::ratio_chroma) instead of YUV
    // Preprocess::normalize: both spaces divided per (light, view) pair by its deviation (spec 6.2), as
    // btfz's pre-processing does; false: not, so the linear space's squared error is linear RGB's
    // (what `btfz compress` with the material's own dictionaries does by default).
    bool normalize = true;
    float epsilon = 1e-5f;         // Preprocess::log_epsilon: the log's offset, and ratio chroma's
    bool separable = true, joint = true;
    CeilingWeighting weighting = CeilingWeighting::Channel;
    // The U and V weights of the channel weighting times this (as `btfz compress --budget-chroma W`). > 0.
    double chroma_weight = 1;
    bool pca = true;               // the PCA baseline at each latent budget
    bool count_dictionaries = true;  // also the points with the truncated bases' bytes counted
    // Issue 14's border-aware values (border_refit.hpp): > 0 refits the kept values of every patch
    // with its border texels that face another patch weighted 1 + B (the plain grid only).
    double border_refit = 0;
    uint32_t overlap = 0;          // texels shared by neighbouring patches (0: the plain grid); 2 o <= m1, m2
    // The price of one coefficient in bytes: 5, the storage formula (2 value + 3 location), or what
    // a file's coded streams store (`btfz info`: stored bytes / coefficients), so that codings compare
    // at equal bytes. > 0.
    double coefficient_bytes = 5;
    // Spec 6.10: the kept values as a reader of a LAYQ file with this drop_bits decodes them
    // (btfz::quantise_values: per patch and channel against the largest |value|); 0 = exact f16.
    unsigned value_drop_bits = 0;
    PcaParams pca_params;
    uint64_t cache_limit_bytes = uint64_t(1) << 30;
    std::function<void(const std::string&)> log;
};

struct CeilingPoint {
    uint32_t latents = 0;          // 0 for a `counts` point
    uint64_t budget = 0;           // bytes allowed (0 for a `counts` point)
    uint64_t coefficients = 0;     // kept, all channels
    std::array<uint64_t, 3> per_channel{};
    uint64_t bytes = 0;            // 9 P + coefficient_bytes x coefficients (rounded up)
    // Columns of each mode's basis the kept coefficients use (1 + the largest index kept; the bases
    // are ordered by eigenvalue): modes m1, m2, nL, nV (separable) or m1, m2, A, - (joint), per channel,
    // and the fp16 bytes of the bases truncated to them (sum over channels and modes of 2 d_k r_k).
    std::array<std::array<uint32_t, 4>, 3> used_columns{};
    uint64_t truncated_dictionary_bytes = 0;
    bool dictionary_counted = false;  // bytes include truncated_dictionary_bytes (counted_points)
    double psnr_rgb = 0;
    double psnr_log = 0;           // compare.hpp's psnr_log (the error of ln(clip(x) + 1e-3 peak))
    double colour_error = 0, colour_error_weighted = 0, delta_e00 = 0;  // compare.hpp's colour figures
    double seam_score = 0;         // compare.hpp's seam score (every patch edge when overlapping)
    double mse = 0;
};

struct CeilingSeries {
    CeilingRepresentation representation = CeilingRepresentation::Separable;
    bool log = true;                     // working space: log (btfz's) or linear
    CeilingWeighting weighting = CeilingWeighting::Coefficient;
    std::array<double, 3> weights{};     // w_c per channel (computed whatever the weighting)
    uint64_t dictionary_bytes_per_channel = 0;
    uint64_t total_coefficients = 0;     // 3 P m1 m2 nL nV
    double fit_seconds = 0, seconds = 0;
    std::vector<CeilingPoint> points;    // latents first (in order), then counts
    // One per latent budget (count_dictionaries): the largest n with 9 P + 5 n + the bases truncated
    // to the columns those n use within the budget.
    std::vector<CeilingPoint> counted_points;
};

struct CeilingPcaPoint {
    uint32_t latents = 0;
    uint64_t budget = 0;
    QualityFigures figures;
    PcaCandidate model;
};

struct CeilingResult {
    std::string source;
    uint32_t width = 0, height = 0, nL = 0, nV = 0, m1 = 0, m2 = 0;
    uint32_t patches = 0;
    uint32_t overlap = 0, stride_x = 0, stride_y = 0;  // stride: m - overlap (the last origin may be closer)
    double taps_per_texel = 1;           // mean number of patches blended per texel
    double peak = 0;
    uint64_t overhead_bytes = 0;         // 9 P: membership and counts of the three channels
    std::vector<CeilingSeries> series;
    std::vector<CeilingPcaPoint> pca;    // one per latent budget
    double pca_seconds = 0, seconds = 0;
};

// Throws std::invalid_argument for bad parameters (zero patch size, an overlap above half a patch or
// a source smaller than one patch with overlap, a budget below 9 P bytes, nothing to compute) and
// std::runtime_error for a source without positive peak or non-finite values.
CeilingResult ceiling(const io::Source& src, const CeilingParams& p);

// Pieces, for tests and other front ends.

// Orthonormal eigenvectors (columns, descending eigenvalue) of a symmetric n x n matrix (column-major).
std::vector<double> ceiling_eigenvectors(const std::vector<double>& gram, uint32_t n);

// Indices (into the concatenation of the keys) of the n largest keys, ties to the lowest index.
std::vector<uint64_t> ceiling_top(const std::vector<float>& keys, uint64_t n);

}  // namespace btfz::engine
