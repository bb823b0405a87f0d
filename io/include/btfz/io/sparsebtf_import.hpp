// Conversion of the SparseBTF reference release (REFERENCE.md section 4) into a btfz Material,
// keeping exactly the published coefficients and memberships.
#pragma once

#include <string>
#include <vector>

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

}  // namespace btfz::io
