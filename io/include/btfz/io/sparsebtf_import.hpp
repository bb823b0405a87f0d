// Conversion of the published SparseBTF reference release into a btfz Material,
// keeping exactly the published coefficients and memberships.
#pragma once

#include <string>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/model.hpp"

namespace btfz::io {

struct SparseBtfImport {
    Material material;
    std::vector<char> absent;          // channels of Y, U, V the release does not provide
    std::vector<std::string> notes;    // one line per finding, printed by the tool
};

// Reads <coefficients>/Coeffs_BTF_<material>_<eps>_{Y,U,V}.bin (whichever exist, at least one),
// <coefficients>/<material>_mean_std.bin, <dictionaries>/DictEnsOrth4D<C>.bin for each present
// channel, and the angle file (lights = views). Within a patch the coefficients are reordered by
// decreasing |value| (ties: lower location first), as the model requires; the set is unchanged.
// 1600 patches are laid out 40 x 40 (400 x 400 texels). Throws std::runtime_error naming the file.
SparseBtfImport import_sparsebtf_release(const std::string& dictionaries_dir, const std::string& coefficients_dir,
                                         const std::string& material, const std::string& angles_file);

// The release's dictionaries alone as an ensemble file's contents: DictEnsOrth4D{Y,U,V}.bin of
// `dictionaries_dir` (whichever exist, at least one), with the published taus (885, 64, 64; Y, U,
// V), epsilon 1e-5, and training metadata that records the published pre-processing (log, YUV,
// per-angle normalisation), so that `btfz compress --ensemble` follows it. Throws
// std::runtime_error naming the folder or file.
EnsembleSet import_sparsebtf_dictionaries(const std::string& dictionaries_dir);

}  // namespace btfz::io
