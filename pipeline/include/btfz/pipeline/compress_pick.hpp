// compress with several candidate ensembles: each is tried at the same budget and the file that
// decodes best is kept, so the dictionary kind (separable or joint angular, spec 6.9) and the
// ensemble are the ones the budget favours (issue 13). The file records its kind as every file does
// (DICT or DICJ, META joint_rank); its settings name the ensemble used.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/pipeline/pipeline.hpp"

namespace btfz::pipeline {

constexpr const char* kOwnDictionaries = "own";

struct PickParams {
    // Two or more ensemble .btfz files (btfz train); with `chroma` or `normalize` one or none is enough (none: the
    // base parameters' own dictionaries, e.g. joint_rank's HOSVD or the default ensemble).
    // The entry kOwnDictionaries ("own") is the material's own dictionaries, fitted by the base's
    // joint_rank (required then; link_ensemble is refused, since the candidates must count the same
    // bytes): shared ensembles against a per-material basis at the same budget (issue 13).
    std::vector<std::string> ensembles;
    // Also try each candidate in both working spaces, YUV and ratio chroma (spec 6.11), and keep
    // the better: the working space chosen per material by the budget (issue 13).
    bool chroma = false;
    // Also try each candidate with and without the per-pair normalisation (spec 6.2's third step:
    // dividing every light-view pair by its standard deviation) and keep the better. Without it the
    // working space's squared error is linear RGB's, which PSNR measures: on brushed metal (own
    // joint basis, 200 x 200, 32 latents) 45.74 dB against 37.40 with it (README). An ensemble file
    // keeps the normalisation it was trained with: only the own dictionaries are tried both ways.
    bool normalize = false;
    uint64_t pairs = 100;                // linear-RGB PSNR over this many random pairs (compare, seed 1)
    void validate(const CompressParams& base) const;  // ParamError "ensemble" / "pairs"
};

struct PickReport {
    struct Candidate {
        std::string ensemble;     // empty: the base parameters' dictionaries
        bool ratio_chroma = false;
        bool normalized = true;   // the file's per-pair normalisation (as compressed)
        uint32_t joint_rank = 0;  // 0: separable (the channels' largest rank otherwise)
        uint64_t bytes = 0;
        double psnr_rgb = 0;
        std::string error;        // why this candidate gave no file (then bytes and psnr are 0)
    };
    std::vector<Candidate> candidates;
    size_t picked = 0;            // index into candidates
    CompressReport report;        // the kept file's compress report
    std::string json() const;     // {"picked": ..., "candidates": [...], "report": {...}}
};

// Compresses `source` once per candidate ensemble with `base` (a budget is required, so the
// candidates are compared at equal bytes) into temporaries beside `out`, measures each with
// pipeline::compare over `pairs` random pairs, renames the best (highest linear-RGB PSNR; ties: the
// earlier candidate) to `out` and removes the others. A candidate whose compress fails (e.g. its
// embedded dictionaries exceed the budget) is recorded with its message; if every one fails, the
// first failure is thrown. Nothing is left at `out` or beside it on failure.
PickReport compress_pick(const std::string& source, const std::string& out, const CompressParams& base,
                         const PickParams& pick, const CompressHooks& hooks = {});

}  // namespace btfz::pipeline
