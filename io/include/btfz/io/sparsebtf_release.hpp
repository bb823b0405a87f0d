// Readers for the files of the SparseBTF reference implementation's published release:
// dictionary ensembles, per-channel coefficient files, per-angle mean/std, and the Bonn angles.
// Each reader validates sizes and index ranges and throws std::runtime_error naming the file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::io {

// DictEnsOrth4D{Y,U,V}.bin: fp16 modes 1..4, each n x n x K column-major. The release does not store
// the shape; it is inferred from the element count assuming m1 = m2 = 10 and nL = nV (10,10,151,151).
Ensemble read_release_dictionaries(const std::string& path, uint32_t K = 8);

// One channel of Coeffs_BTF_<name>_<eps>_{U,V}.bin, locations converted to our linear index
// (Shape::index of the stored l1..l4) and kept in the file's per-patch order.
struct ReleaseCoefficients {
    Shape shape;
    std::vector<uint8_t> membership;   // one per patch, 0-based
    std::vector<uint16_t> counts;      // one per patch
    std::vector<uint32_t> locations;   // sum(counts), linear idx
    std::vector<uint16_t> values;      // sum(counts), fp16 bits
};
// The file does not store the patch count; `patches` is it (1600 for 400 x 400 texels). Validated:
// dims non-zero with product < 2^24, the size equation, sum of counts, each l_j < dims[j],
// membership < K.
ReleaseCoefficients read_release_coefficients(const std::string& path, uint32_t K = 8,
                                              uint32_t patches = 1600);

// <name>_mean_std.bin: nL*nV float64 means then as many standard deviations, j = view*nL + light
// (identical to our j = l + nL*v). Returns log + yuv + normalize on, epsilon 1e-5.
Preprocess read_release_mean_std(const std::string& path, uint32_t nL, uint32_t nV);

// bonn_angles.bin: 3 rows of n float64 (phi, elevation, 1-based index); theta = pi/2 - elevation.
std::vector<Direction> read_release_angles(const std::string& path);

}  // namespace btfz::io
