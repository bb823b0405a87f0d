// The default ensembles btfz ships (data/ensembles/): trained by `btfz train` on the built-in
// synthetic presets, each with its recorded command line and provenance, so that
// `btfz compress` has trained dictionaries when no --ensemble is given.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "btfz/io/preprocess.hpp"
#include "btfz/model.hpp"

namespace btfz::io {

struct DefaultEnsemble {
    std::string path;          // the ensemble .btfz
    Shape shape;               // m1 x m2 x nL x nV it was trained at
    PreprocessOptions pre;     // the pre-processing its training data had (compress must match)
    std::string description;   // one line: what it was trained on
};

// Folders searched, in order: $BTFZ_DATA_DIR, the installed share/btfz, the source tree's data/.
std::vector<std::string> data_dirs();

// The entries of every ensembles/index.txt in data_dirs() whose file exists. Index lines:
// FILE M1 M2 NL NV LOG YUV NORMALIZE DESCRIPTION... ('#' starts a comment).
std::vector<DefaultEnsemble> default_ensembles();

// The pre-processing an ensemble's training recorded: the "log", "yuv" and "normalize" flags of the
// "parameters" object that `btfz train` writes into the training JSON. nullopt when it records none
// (files from before the flags, or from other writers: their data were log YUV normalised).
std::optional<PreprocessOptions> ensemble_preprocess(const std::string& training_json);

// The first default ensemble for this data-point shape, if any.
std::optional<DefaultEnsemble> find_default_ensemble(const Shape& s);

}  // namespace btfz::io
