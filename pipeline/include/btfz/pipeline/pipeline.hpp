// The btfz pipelines as a library: one entry point each for compress, train and compare. The
// command line (tools/), the Python module (python/) and the MPI drivers call these; they parse
// nothing and print nothing. Parameters are plain structs whose ranges and defaults are defined
// here and checked by validate() (ParamError names the parameter, pipeline/params.hpp); hooks
// report progress and status lines to whoever drives the run.
//
//   source -> pre-processing -> patch batches -> engine (Algorithm 2) -> streaming writer
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "btfz/engine/compress.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/format.hpp"
#include "btfz/pipeline/params.hpp"

namespace btfz::io {
class Source;
}

namespace btfz::pipeline {

// Status lines ("default ensemble ...", "statistics pass ...") go to `note`; nullptr: silent.
using Note = std::function<void(const std::string&)>;

// ---------------------------------------------------------------------------------------------
// compress: a source into a material .btfz (spec section 9).

// The zstd level a budget's search measures its files at, before CompressParams::zstd_level's.
constexpr int kSearchZstdLevel = 6;

struct CompressParams {
    // Dictionaries. `ensemble`: an ensemble .btfz (btfz train). Empty: the shipped default
    // ensemble for the source's shape (data/ensembles/, io/default_ensemble.hpp) when
    // default_ensemble and neither dicts nor seed is set; otherwise `dicts` random orthonormal
    // dictionaries from `seed` (an untrained baseline).
    std::string ensemble;
    bool default_ensemble = true;
    bool link_ensemble = false;           // name the ensemble file (spec 6.4) instead of embedding it
    std::optional<uint32_t> dicts;        // default 8, kKMin..kKMax
    std::optional<uint64_t> seed;         // default 1
    // Without `ensemble`: fit one dictionary per channel (K = 1) to the material itself by a
    // truncated HOSVD, embedded in the file, the kind per channel Y, U, V (spec 6.9): R > 0 the joint
    // angular kind (U1, U2 from the patch-mode Grams, an (nL nV) x R basis from the pair-mode Gram;
    // engine::hosvd_joint_ensemble), 0 the separable kind (U1..U4 from the four mode Grams;
    // engine::hosvd_separable_ensemble). E.g. {128, 0, 0}. Each 0..nL nV (ParamError "joint_rank");
    // exclusive with ensemble, dicts and link_ensemble. With an ensemble its own kinds are used.
    std::optional<std::array<uint32_t, 3>> joint_rank;
    // Coefficients per patch and channel (Y, U, V), capped at the data-point size. Default 885,64,64.
    std::optional<std::array<uint32_t, 3>> tau;
    // A global budget instead of tau (exclusive with it and with each other): the whole file in
    // at most budget_latents fp16 latents per texel (2 * texels * N bytes) or budget_bytes bytes.
    std::optional<double> budget_latents;
    std::optional<uint64_t> budget_bytes;
    std::string budget_space;                          // log-rgb (default), normalised, linear-rgb
    std::optional<std::array<double, 3>> budget_weights;  // instead of budget_space
    // Issue 14's chroma budget: the U and V weights (of any space above, per patch too) times this,
    // so that colour errors count more than their squared linear-RGB size. 1: off; > 0.
    double budget_chroma = 1;
    // Issue 14's border-aware allocation (engine::BudgetParams::border): errors on a patch's border
    // texels count (1 + budget_border) times. 0: off; >= 0.
    double budget_border = 0;
    // Issue 14's border-aware values (engine/border_refit.hpp): after the allocation, the kept values
    // of every patch are refitted by least squares with its border texels that face another patch
    // weighted (1 + border_refit); the file is then fitted to the budget again. 0: off; >= 0.
    double border_refit = 0;
    // The weight chosen per material instead (exclusive with border_refit > 0): the file is fitted
    // without the refit and with B = 1, 2, 4, 8, 16 in turn, each decoded and measured over
    // seam_pairs random pairs (btfz compare's pairs: seed 1); the first whose seam score (decoded
    // minus source) is at most seam_target is kept, after one more try at the midpoint below it; where
    // none is, the one with the lowest score. Needs the channels Y, U, V.
    bool border_refit_auto = false;
    double seam_target = 0.04;   // with border_refit_auto; issue 14's goal is 0.05 (finite, >= 0)
    uint64_t seam_pairs = 100;   // with border_refit_auto; >= 1
    uint32_t budget_tau_max = 0;                       // 0: derived from the budget
    double epsilon = 1e-5;                // error threshold per element, normalised space (not normalised:
                                          // times the mean per-pair variance, the channels' recorded epsilon)
    std::string channels = "YUV";
    std::array<uint32_t, 2> patch{10, 10};  // texels, 1..kPatchMax
    std::array<uint32_t, 2> tile{8, 8};     // patches, 1..kTileMax
    uint32_t batch = 0;                     // patches per engine batch; 0: as many as fit 64 MiB
    // Pre-processing; unset: as the ensemble was trained (its training JSON), else on, except
    // normalize with the material's own dictionaries (joint_rank, no ensemble) in the linear space
    // (log off) with a budget: off there, so the coded squared error is linear RGB's (README).
    std::optional<bool> log, yuv, normalize;
    // The ratio-chroma working space (spec 6.11, a v1.3 file): f(Y), U / (Y + e), V / (Y + e).
    // Needs yuv; the budget allocation then weighs errors in linear RGB per patch (its default
    // log-rgb weights assume plain YUV). Unset: as the ensemble was trained (its training JSON), else off.
    std::optional<bool> ratio_chroma;
    // Ratio chroma's offset e (spec 6.11: the file's log_epsilon) in the source's linear units; unset:
    // 1e-5. A larger e makes U / (Y + e) a plain difference below Y ~ e, where a ratio steps with
    // every shadow and highlight: fabric's own joint dictionaries, 400 x 400, 40 x 40 patches, 32
    // latents (README, "Fabric's colour"). Needs ratio_chroma on and no ensemble; finite, > 0.
    std::optional<double> chroma_offset;
    bool early_stop = true;
    StreamEncoding stream_encoding = StreamEncoding::Layered;
    // Spec 6.10: low f16 mantissa bits dropped from each value (LAYQ codes, a v1.3 file); 0 = exact
    // f16 values, 1..10 (layered streams only). Unset: 8 with a budget, layered streams and the
    // linear working space (it buys 0.6-2 dB at equal bytes there, README "Quantised values"), else
    // 0: in the log space a value's error multiplies the reflectance, and d = 8 lost 0.4-0.7 dB of
    // linear-RGB PSNR against exact f16 values (UBO2014 leather, 32-128 latents, bench/rd_ubo2014.md).
    std::optional<uint32_t> value_drop_bits;
    uint32_t drop_bits(bool log_space) const {
        return value_drop_bits.value_or(budgeted() && stream_encoding == StreamEncoding::Layered && !log_space ? 8u
                                                                                                               : 0u);
    }
    // Spec 6.12: the per-pair normalisation table as NORM (F32, 8 nL nV bytes) or NRMH (F16 in two
    // byte planes, 4 nL nV bytes, a v1.4 file: 49 KB instead of 162 KB after zstd at the UBO2014
    // direction set). With F16 the statistics are rounded to f16 before any patch is normalised, so
    // the encoder works with what a reader decodes. Unset: F16 with a budget and layered streams (as
    // value_drop_bits), else F32, so unbudgeted files stay as before; a table that f16 cannot hold
    // (a stddev below 2^-24, a value beyond 65504) falls back to F32 then, and is a ParamError when
    // F16 is asked for.
    std::optional<NormTable> norm_table;
    NormTable norm_encoding() const {
        return norm_table.value_or(budgeted() && stream_encoding == StreamEncoding::Layered ? NormTable::F16 : NormTable::F32);
    }
    // The zstd level of the file's chunks (spec 5.3 allows any; readers do not see it), 1..22.
    // A budget's search measures its files at level 6 and then moves into what this level saves
    // (engine::BudgetParams::final_zstd_level). Level 19 stores the coefficient streams in 5-8%
    // fewer bytes than level 6, for 10-20 s more per 400 x 400 file on 2 cores (README, "zstd level").
    int zstd_level = 19;
    std::string device;      // engine::Backend selector ("" = $BTFZ_DEVICE or best)
    bool reference = false;  // the plain C++ reference kernels

    bool budgeted() const { return budget_latents || budget_bytes; }
    // The material's own dictionaries: no ensemble file, the HOSVD of joint_rank's kinds.
    bool own_dictionaries() const { return ensemble.empty() && joint_rank.has_value(); }
    // Checks every value and every combination; throws ParamError. compress() calls it.
    void validate() const;
};

struct CompressHooks {
    Note note;
    std::function<void(const engine::CompressProgress&)> progress;
};

struct CompressReport {
    std::string file, source, device, ensemble;  // ensemble: its path, or "random orthonormal, seed S"
    uint32_t width = 0, height = 0, patches = 0, m1 = 0, m2 = 0, nL = 0, nV = 0, K = 0;
    uint64_t bytes = 0;                       // the file written
    bool dictionaries_embedded = true;
    uint64_t bytes_with_dictionaries = 0, bytes_without_dictionaries = 0;  // the same file both ways
    uint64_t ensemble_file_bytes = 0;         // the shared ensemble file (counted once for many materials)
    bool streamed = false;                    // tiles went to disk as they were encoded
    // Budget (budgeted only).
    bool budgeted = false;
    uint64_t budget_bytes = 0;
    std::string budget_space;
    std::array<double, 3> weights{};          // per channel slot Y, U, V
    bool weights_per_patch = false;           // linear-rgb: weights are the mean over patches
    uint64_t empty_file_bytes = 0, candidates = 0, kept = 0;
    uint32_t tau_max = 0, files_measured = 0, lists_at_tau_max = 0;
    uint32_t encodings = 0;                   // Algorithm 2 passes: more than 1 when a derived cap grew
    int zstd_level = 0;                       // the file's chunks
    uint32_t final_files = 0;                 // of files_measured, at zstd_level (after the search's level 6)
    uint64_t search_kept = 0;                 // coefficients kept at the search's level, before zstd_level's files
    bool pool_exhausted = false;
    double threshold = 0, weighted_error = 0;
    double border_refit = 0;                  // the border weight of the file's values (0: projections)
    struct RefitTrial {                       // border_refit_auto: every weight tried, in order
        double border_refit = 0;
        uint64_t bytes = 0;
        double psnr_rgb = 0, seam_score = 0;  // over seam_pairs random pairs
    };
    std::vector<RefitTrial> refit_trials;
    double seam_target = 0;                   // border_refit_auto's target
    struct Channel {
        char name = 'Y';
        uint32_t slot = 0, tau = 0, reached = 0;
        uint32_t cap = 0;                          // budgeted: candidates per patch Algorithm 2 supplied
        uint64_t coefficients = 0;
        double error = 0, energy = 0, snr_db = 0;  // per element, normalised space
        bool gram = false;                         // errors by the Gram model (else energy)
    };
    std::vector<Channel> channels;
    double snr_db = 0;   // all channels together
    double seconds = 0;
    std::string error_measured_on;  // "Algorithm 2, data points" or "decoded file, texels inside the image"

    std::string json() const;  // the `btfz compress --json` report
};

// Compresses `source` (io::open_source syntax: a path or synth:...) or an open source into `out`,
// atomically (nothing at `out` unless it succeeds). Without a budget the tiles are encoded in
// tile-row order and streamed to disk, so memory is bounded by a batch and a row of tiles, not
// by the material. Throws ParamError for bad parameters, btfz::IoError / FormatError for files.
CompressReport compress(const std::string& source, const std::string& out, const CompressParams& params,
                        const CompressHooks& hooks = {});
CompressReport compress(io::Source& source, const std::string& out, const CompressParams& params,
                        const CompressHooks& hooks = {});

// ---------------------------------------------------------------------------------------------
// train: an ensemble .btfz from the patches of several sources (Algorithm 1, engine/train.hpp).

struct TrainParams {
    std::vector<std::string> inputs;  // io::open_source syntax
    // Open sources trained on after `inputs` (e.g. numpy arrays from the Python module); each is
    // named by its describe() text in the canonical JSON. inputs and sources: at least one in all.
    std::vector<std::shared_ptr<io::Source>> sources;
    uint32_t dicts = 8;               // K, kKMin..kKMax
    // The dictionary kind, one value for every channel or one per channel (like tau; empty: all
    // separable): 0 separable dictionaries; R > 0 the joint angular kind (spec 6.9) with an
    // (nL nV) x R basis over the light-view pairs, 1 <= R <= nL nV (checked against the inputs;
    // ParamError "joint_rank"). E.g. {128, 0, 0}: Y joint, U and V separable. Training with any
    // joint channel runs on the native backend (the automatic device choice).
    std::vector<uint32_t> joint_rank;
    std::vector<uint32_t> tau;        // one value for all channels or one per channel (required)
    double epsilon = 1e-5;
    std::string channels;             // "" = Y,U,V, or those every coefficient-only input holds
    uint64_t seed = 1;
    uint64_t max_points = 0;          // 0 = all patches; else an evenly spaced subset
    std::array<uint32_t, 2> patch{10, 10};
    uint32_t batch = 16;
    uint32_t max_iterations = 30, max_rounds = 24;
    double dict_tol = 1e-4, binary_tol = 1e-6;
    engine::ErrorScale error_scale = engine::ErrorScale::per_element;
    double beta_start = 0;            // 0 = auto (beta_scale / e0)
    double beta_scale = 1.0, perturb = 0.02;
    bool log = true, yuv = true, normalize = true;
    bool ratio_chroma = false;  // train in the ratio-chroma working space (spec 6.11); recorded in the training JSON
    uint64_t cache_mb = 1024;         // training set held in memory up to this size
    std::string checkpoint;           // "" = OUT.ckpt (removed after success)
    std::string resume;               // a checkpoint to continue from (same parameters)
    std::string device;

    void validate() const;
    // The canonical parameters JSON recorded in checkpoints and the ensemble's training JSON: a
    // checkpoint resumes only the run with the same text.
    std::string canonical_json() const;
};

struct TrainHooks {
    Note note;
    // Per channel name and progress of the running channel.
    std::function<void(char channel, const engine::TrainProgress&)> progress;
    const std::atomic<bool>* stop = nullptr;  // set: stop after the current iteration (checkpointed)
};

struct TrainReport {
    bool finished = false;        // false: stopped by `stop`; the checkpoint holds the last iteration
    std::string checkpoint;       // its path
    uint64_t points = 0;
    std::string device;
    struct Channel {
        char name = 'Y';
        uint32_t rounds = 0;
        double beta = 0, seconds = 0;
    };
    std::vector<Channel> channels;
    std::string file;             // the ensemble written (when finished)
    std::string json() const;     // the `btfz train --json` report
};

// Thrown by train() when an input cannot be used (no RGB, other shape, missing channel); names
// the input. Files that cannot be read throw btfz::IoError.
struct InputError : std::invalid_argument {
    using std::invalid_argument::invalid_argument;
};

TrainReport train(const TrainParams& params, const std::string& out, const TrainHooks& hooks = {});

// One ensemble holding the dictionaries of several, in order (pipeline/src/merge.cpp): e.g. one
// trained per class of material, so Algorithm 2's membership picks among all of them. The parts
// must agree in channels, shape, kind and joint rank per channel, and the recorded working space
// (io::ensemble_preprocess); K in all at most 256. Each channel's tau and epsilon are the first
// part's. The training metadata records the working space and every part's own metadata.
// ParamError "inputs" names the part and what differs.
EnsembleSet merge_ensembles(const std::vector<EnsembleSet>& parts, const std::vector<std::string>& names = {});
struct MergeReport {
    uint32_t K = 0, channels = 0;
    std::vector<uint32_t> parts;  // K of each part
};
// Reads the files, merges them and writes `out` atomically (no file on error).
MergeReport merge_ensembles(const std::vector<std::string>& inputs, const std::string& out);

// "total" or "per-element" (also "per_element"): TrainParams::error_scale.
engine::ErrorScale parse_error_scale(const char* name, const std::string& v);

}  // namespace btfz::pipeline

// ---------------------------------------------------------------------------------------------
// compare: quality per byte of a .btfz against its source, beside the PCA baseline at the same
// bytes (engine/compare.hpp has the definitions of every figure).

#include "btfz/engine/compare.hpp"

namespace btfz::pipeline {

struct CompareParams {
    engine::CompareParams engine;          // pairs, seed, baseline, sweep (bytes), PCA, cache, heatmap, threads
    std::vector<double> baseline_latents;  // more baseline budgets in fp16 latents per texel (2 bytes x texels)
    void validate() const;
};

struct CompareReport {
    std::string source, file;
    uint64_t file_bytes = 0, external_dictionary_bytes = 0;  // the bytes counted: both
    uint64_t seed = 1;
    engine::CompareResult result;
    std::string json() const;  // the `btfz compare --json` report
};

// Reads `file` (its size, and its fp16 dictionaries when it names an external ensemble, are the
// bytes of the comparison), opens `source` and compares. IoError / FormatError name the file.
CompareReport compare(const std::string& source, const std::string& file, const CompareParams& params,
                      const Note& note = {});
// The same with an open source (e.g. an in-memory array from the Python module).
CompareReport compare(io::Source& source, const std::string& file, const CompareParams& params, const Note& note = {});

}  // namespace btfz::pipeline
