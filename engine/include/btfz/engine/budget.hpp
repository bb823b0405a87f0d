// Budgeted compression (issue 8, "Budgets, not taus"): Algorithm 2 runs once per patch and channel
// at a generous tau (compress_patches), then one global choice over all patches and channels of how
// many of each patch's coefficients the file keeps, so that the whole file (dictionaries included
// when embedded) fits a byte budget and the weighted error is as small as the greedy finds.
//
// Why a prefix of each patch's list: within a patch the coefficients come in decreasing |s| and,
// with orthonormal dictionaries, keeping coefficient i lowers the squared error by s_i^2 (the
// energy identity of the spec's "Errors" section), so the reductions of one patch are
// non-increasing and the greedy "largest reduction per byte first" over all patches keeps a prefix
// of every list. Every coefficient costs the same 5 bytes in the storage formula (fp16 value and
// 3-byte location, spec section 6.7), so reduction per byte orders like reduction per coefficient,
// and the greedy is a global threshold on  weight(channel) x weight(patch) x s^2.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "btfz/engine/compress.hpp"
#include "btfz/format.hpp"
#include "btfz/io/source.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

// Squared-error weight of each channel slot (0, 1, 2 = Y, U, V, or R, G, B without the colour
// transform) in the space the allocation minimises. The default measures the error in log RGB: the
// normalisation (spec section 8.2) divides all three channels of a (light, view) pair by the same
// standard deviation, so it does not change their balance; the inverse colour transform maps a unit
// error in one channel to the RGB error vector of that channel's column of the YUV -> RGB matrix,
// so the channel's weight is the squared norm of that column (Y: 3, U: 0.39465^2 + 2.03211^2 =
// 4.285, V: 1.13983^2 + 0.58060^2 = 1.636; errors of different channels come from independent
// encodings and are taken as uncorrelated). Without the colour transform every weight is 1.
std::array<double, 3> log_rgb_channel_weights(const Preprocess& pre);

// Fraction of each patch's texels that lie inside the image (edge patches carry clamped copies
// that are never decoded, so their error counts only for the texels a decoder shows).
std::vector<double> inside_fraction(const Material& m);

// Weights that measure the error in linear RGB, per patch and channel slot. A normalised-space
// error d of channel c at texel t and pair j is, to first order, a linear-RGB error of
// (rgb_k + log_epsilon) * std_j * M_kc * d in colour k (M = YUV -> RGB; the log's derivative is
// rgb + log_epsilon). A coefficient's atom has unit energy spread over the patch, so its squared
// error counts with the patch mean of a_c(t, j) = std_j^2 * sum_k (rgb_k + log_epsilon)^2 M_kc^2,
// taken over the texels inside the image (divided by all m1 m2 nL nV elements, so edge patches
// count by their inside part). One pass over the source. Where a step of the pre-processing is off,
// its factor is 1 (no log: rgb + log_epsilon -> 1; no YUV: M = I; no normalisation: std = 1).
std::vector<std::array<double, 3>> linear_rgb_patch_weights(const io::Source& src, const Preprocess& pre,
                                                            uint32_t m1, uint32_t m2);

struct BudgetParams {
    uint64_t budget_bytes = 0;                 // the file, as written with `write`, is at most this
    std::array<double, 3> weight{1, 1, 1};     // per channel slot (the slot of channel c is "YUV" or "RGB" index)
    // Optional: one weight per patch and channel slot, used instead of weight x inside fraction.
    std::vector<std::array<double, 3>> patch_weight;
    // Issue 14's border-aware allocation: a coefficient's key is weighted error reduction times
    // (1 + border x b), b the share of its atom's energy on the patch's border texels (the first
    // and last row and column, where seams are: b = 1 - in1 in2, in_j the energy of the spatial
    // atom's column on rows 1 .. m_j - 2 of U(j, k); the angular part does not change it). That is
    // the reduction of interior error + (1 + border) x border error, cross terms between atoms on
    // the border left out. A list is then no longer non-increasing in its key, so the kept set of
    // a patch is every candidate above the threshold, kept in magnitude order (a subset of a
    // magnitude-ordered list is one). 0: off (prefixes, as above).
    double border = 0;
    WriteOptions write;                        // tiles, zstd level, external ensemble
    uint32_t max_files = 64;                   // files assembled while searching (each is measured)
    // The zstd level of the file returned, when it differs from write.zstd_level (0: the same).
    // The search runs at write.zstd_level (fast); then a few files at this level (slower, smaller:
    // level 19 stores the coefficient streams in 5-8% fewer bytes than level 6) move the threshold
    // up into the bytes it saves: at most max_final_files more, stopping within 0.1% of the budget.
    int final_zstd_level = 0;
    uint32_t max_final_files = 6;
};

struct BudgetFit {
    Material material;               // the pool's material with the chosen counts
    std::vector<uint8_t> bytes;      // its file, exactly as measured (<= budget)
    uint64_t coefficients = 0;       // kept, all channels
    uint64_t pool_coefficients = 0;  // candidates Algorithm 2 supplied
    double threshold = 0;            // weighted s^2 of the least kept coefficient (0 when none)
    uint64_t empty_bytes = 0;        // the file with every count 0: the least any budget must allow
    uint32_t files = 0;              // files assembled and measured (at both levels)
    uint32_t final_files = 0;        // of them, at final_zstd_level
    uint64_t search_coefficients = 0;  // kept at the search's zstd level, before the final level's files
    bool pool_exhausted = false;     // every candidate fits: raise tau_max to use the rest of the budget
    uint64_t whole_lists = 0;        // (patch, channel) keeping all tau_max candidates (the cap binds there)
    std::vector<uint64_t> whole_lists_per_channel;  // the same, per channel of the material
};

// Bytes of `m` (its ensembles, metadata, normalisation) with every count 0.
uint64_t empty_file_bytes(const Material& m, const WriteOptions& w);

// The allocation. `pool` holds Algorithm 2's result at tau_max (compress_patches: membership, and
// per patch the coefficients in decreasing |value|; SparseChannel::tau = tau_max), `slot[c]` the
// weight slot of pool channel c.
// Searches the global threshold with the real file size (zstd included) and keeps the largest
// number of coefficients whose file fits. Throws std::invalid_argument when even the empty file
// exceeds the budget. Memory besides the pool (6 bytes a candidate: 4-byte location, fp16 value):
// one truncated copy (at most 6 bytes a candidate), one float key per candidate (two with border
// weights: the unsorted ones too), and two files
// (the best so far and the one being measured, each at most a little over the budget): at most
// 16 bytes per candidate with the pool (20 with border weights), i.e. patches x channels x tau_max x
// 16 bytes, plus 2 budgets.
BudgetFit fit_budget(const Material& pool, const std::vector<uint32_t>& slot, const BudgetParams& p);

// The error of the decoded file against the data points, per channel, in the normalised space:
// mean squared error and mean energy per element over the texels inside the image, every sampled
// (light, view) pair. `decoded` is the material as a reader sees it (fp16 dictionaries and values,
// e.g. read_material_memory of the written bytes); `slot[c]` is its channel c's slot in `read`.
// Decoding reconstructs each patch with its dictionary (Kernels::reconstruct), which is Eq. 1 of
// the paper for every element, as the format's Evaluator computes it one element at a time.
// `reached` counts patches whose decoded error per element is <= the channel's epsilon.
std::vector<ChannelQuality> decoded_quality(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                            const Material& decoded, const std::vector<uint32_t>& slot,
                                            const PatchReader& read, uint32_t batch);

}  // namespace btfz::engine
