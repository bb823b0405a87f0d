// compress-many: a list of materials through pipeline::compress into one folder, with a summary
// (CSV and JSON) and resume; under mpirun rank 0 hands the materials out as ranks free up
// (pipeline/distributed.hpp's work queue). README: "Many machines (MPI)".
#pragma once

#include <cstdint>
#include <string>

#include "btfz/pipeline/pipeline.hpp"

namespace btfz::pipeline {

struct ManyReport {
    bool root = true;           // this process wrote the summary (rank 0)
    uint64_t materials = 0, failed = 0;
    std::string summary_json;   // the summary.json text (rank 0)
};

// `list_path`: one source per line (io::open_source syntax; blank lines and # comments skipped).
// Outputs go to out_dir/NAME.btfz (NAME from the file name, or the synth: preset and parameters;
// a name met twice gets _LINE appended); out_dir/summary.csv and summary.json are rewritten
// atomically as each material finishes. Outputs that exist and validate are skipped. A failed
// material is recorded with its message (ManyReport::failed), not thrown. Each row has the compress
// report's SNR and, with psnr_pairs > 0, the linear-RGB PSNR of the decoded file against its source
// (pipeline::compare over psnr_pairs random pairs, seed 1; empty where the source has no RGB).
ManyReport compress_many(const std::string& list_path, const std::string& out_dir, const CompressParams& params,
                         const Note& note = {}, uint64_t psnr_pairs = 100);

}  // namespace btfz::pipeline
