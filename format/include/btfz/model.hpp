// btfz in-memory model: what a .btfz file holds, independent of how it is stored.
// Shared by the format library, the engine and the tools; the byte layout is spec/btfz-v1.md.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace btfz {

// Shape of one data point: one colour channel of an m1 x m2 texel patch over nL lights x nV views.
// Linear element index (used for locations, data-point buffers and the 3-byte location stream):
//   idx = i1 + m1 * (i2 + m2 * (l + nL * v))      (first index fastest, like the reference release)
struct Shape {
    uint32_t m1 = 0, m2 = 0, nL = 0, nV = 0;
    uint32_t dim(int mode) const { return mode == 0 ? m1 : mode == 1 ? m2 : mode == 2 ? nL : nV; }
    uint64_t size() const { return uint64_t(m1) * m2 * nL * nV; }
    uint64_t index(uint32_t i1, uint32_t i2, uint32_t l, uint32_t v) const {
        return i1 + uint64_t(m1) * (i2 + uint64_t(m2) * (l + uint64_t(nL) * v));
    }
    bool operator==(const Shape& o) const { return m1 == o.m1 && m2 == o.m2 && nL == o.nL && nV == o.nV; }
    bool operator!=(const Shape& o) const { return !(*this == o); }
};

// A direction on the upper hemisphere: theta polar angle from +z, phi = atan2(y, x), radians.
struct Direction {
    float theta = 0, phi = 0;
};

// An ensemble of K dictionaries for one channel, of one of two kinds (spec sections 6.3, 6.9):
//
// - separable (joint_rank == 0): dictionary k is four orthonormal square matrices U(j,k) of size
//   n_j x n_j (n = m1, m2, nL, nV); a core tensor is m1 x m2 x nL x nV.
// - joint angular (joint_rank = r > 0): dictionary k is three matrices: U(0,k) m1 x m1, U(1,k)
//   m2 x m2, and U(2,k) of A x r with orthonormal columns over the A = nL nV (light, view) pairs,
//   row j = l + nL v; mode[3] is empty. A core tensor is m1 x m2 x r, location l1 + m1 (l2 + m2 l3).
//
// Storage per mode j, column-major per k, rows(j) x atoms(j) per matrix:
//   U(j,k)[row r, atom a] = mode[j][k * rows(j) * atoms(j) + a * rows(j) + r]
struct Ensemble {
    uint32_t K = 0;
    Shape shape;              // the data shape (m1, m2, nL, nV) of the material, for both kinds
    uint32_t joint_rank = 0;  // 0: separable kind; r > 0: joint angular kind with r atoms, r <= nL nV
    std::array<std::vector<float>, 4> mode;

    bool joint() const { return joint_rank != 0; }
    int mode_count() const { return joint() ? 3 : 4; }
    // Rows of mode j's matrices (the data dimension) and their columns (atoms).
    uint32_t rows(int j) const {
        return joint() && j == 2 ? shape.nL * shape.nV : joint() && j == 3 ? 0 : shape.dim(j);
    }
    uint32_t atoms(int j) const { return joint() && j == 2 ? joint_rank : joint() && j == 3 ? 0 : shape.dim(j); }
    // Elements of one core tensor; every location is < core_size().
    uint64_t core_size() const {
        return joint() ? uint64_t(shape.m1) * shape.m2 * joint_rank : shape.size();
    }

    float at(int j, uint32_t k, uint32_t r, uint32_t a) const {
        const uint64_t n = rows(j), c = atoms(j);
        return mode[j][k * n * c + a * n + r];
    }
    // Number of fp16 elements the file stores for this ensemble:
    // K (m1^2 + m2^2 + nL^2 + nV^2) separable, K (m1^2 + m2^2 + nL nV r) joint.
    uint64_t element_count() const {
        uint64_t s = 0;
        for (int j = 0; j < mode_count(); ++j) s += uint64_t(rows(j)) * atoms(j);
        return s * K;
    }
};

// How the coefficients of one channel were encoded (recorded in the file).
enum class ErrorModel : uint8_t {
    Energy = 0,  // error = ||X||^2 - sum kept s^2 (exact only for orthonormal dictionaries)
    Gram = 1,    // error = ||X - D s||^2 evaluated exactly through the dictionaries' Gram matrices
};

// The sparse representation of one channel: per patch a membership, a count and `count`
// coefficients (location + fp16 value), patch after patch, within a patch by decreasing |value|.
struct SparseChannel {
    char name = 'Y';             // 'Y', 'U', 'V' (or 'R', 'G', 'B' when no colour transform)
    uint32_t tau = 0;            // maximum coefficients per patch
    float epsilon = 0;           // error threshold, mean squared error per element (working space)
    ErrorModel error_model = ErrorModel::Energy;
    bool encoded_with_fp16 = false;  // true when the encoder had only fp16 dictionaries
    Ensemble ensemble;           // values as decoded from fp16 when read from a file
    std::vector<uint8_t> membership;  // one per patch, < K
    std::vector<uint16_t> counts;     // one per patch, <= tau
    std::vector<uint32_t> locations;  // sum(counts) entries, each < ensemble.core_size() < 2^24
    std::vector<uint16_t> values;     // sum(counts) entries, IEEE binary16 bits
};

// Pre-processing applied before encoding (spec sections 6.1, 8.2); undone in reverse at decode.
struct Preprocess {
    bool log = true;              // c' = log(c + log_epsilon)
    float log_epsilon = 1e-5f;
    bool yuv = true;              // BT.601 analog RGB -> YUV
    // Ratio chroma (with yuv; issue 13's DFMF-style working space): the channels are f(Y),
    // U / (Y + log_epsilon), V / (Y + log_epsilon) of linear RGB's YUV, f = ln(Y + log_epsilon) with
    // log, else Y, so a luminance error leaves the chromaticity alone.
    bool ratio_chroma = false;
    bool normalize = true;        // per (light, view): (c - mean_j) / std_j
    std::vector<float> mean;      // nL * nV, j = l + nL * v   (empty when !normalize)
    std::vector<float> stddev;    // nL * nV
};

// A skippable chunk the library does not interpret (spec section 4: tools that rewrite a file copy
// unknown skippable chunks unchanged). The first letter of its type is lower case.
struct ExtraChunk {
    std::array<char, 4> type{};
    uint8_t channel = 0xFF;
    uint32_t tile = 0xFFFFFFFFu;
    std::vector<uint8_t> payload;
};

// A compressed material.
struct Material {
    uint32_t width = 0, height = 0;   // texels
    uint32_t m1 = 10, m2 = 10;        // patch size
    std::vector<Direction> lights, views;
    Preprocess pre;
    uint32_t K = 0;
    std::vector<SparseChannel> channels;  // 1..3 channels, any subset of Y, U, V
    std::string writer;                   // e.g. "btfz 0.1.0"
    std::string settings;                 // writer settings, JSON text
    std::vector<ExtraChunk> extra_chunks; // skippable chunks read from a file, written back as they were

    // Patches cover the image; edge patches extend past it (those texels are clamped copies and
    // are never decoded). Patch index p = px + patches_x() * py.
    uint32_t patches_x() const { return (width + m1 - 1) / m1; }
    uint32_t patches_y() const { return (height + m2 - 1) / m2; }
    uint32_t patch_count() const { return patches_x() * patches_y(); }
    Shape shape() const { return Shape{m1, m2, uint32_t(lights.size()), uint32_t(views.size())}; }
};

}  // namespace btfz
