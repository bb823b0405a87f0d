// Pre-processing of the reference implementation (SparseBTF supplement; spec section 8.2) and the patch stream
// that turns a Source into data points for the engine.
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/io/source.hpp"
#include "btfz/model.hpp"

namespace btfz::io {

// Which steps to apply; the statistics are computed by compute_statistics().
struct PreprocessOptions {
    bool log = true;
    float log_epsilon = 1e-5f;
    bool yuv = true;
    bool ratio_chroma = false;  // Preprocess::ratio_chroma (needs yuv)
    bool normalize = true;
};

// One streaming pass over the source: per (light, view) pair j = l + nL * v, the mean over all
// texels and the three channels of the (log, YUV) values and their standard deviation.
// Returns a Preprocess with mean/stddev filled (empty when !normalize).
Preprocess compute_statistics(const Source& src, const PreprocessOptions& opt);

// Forward transform of one block of RGB values (layout of Source::read_rgb, n texels per
// (l, v) slab) into channel values in place: channel order Y, U, V (or R, G, B without yuv).
void forward(const Preprocess& pre, uint32_t nL, uint32_t nV, uint64_t texels_per_slab, float* block);
// Exact inverse of forward().
void inverse(const Preprocess& pre, uint32_t nL, uint32_t nV, uint64_t texels_per_slab, float* block);

// Single-sample versions (used by decoders): c[3] in channel space at pair j <-> rgb[3].
void forward_sample(const Preprocess& pre, uint32_t j, const float rgb[3], float c[3]);
void inverse_sample(const Preprocess& pre, uint32_t j, const float c[3], float rgb[3]);

// Streams the patches of a source as data points, a batch at a time.
// Patch p = px + patches_x * py covers texels [px*m1, px*m1+m1) x [py*m2, py*m2+m2).
class PatchStream {
public:
    PatchStream(const Source& src, const Preprocess& pre, uint32_t m1, uint32_t m2);
    uint32_t patch_count() const;
    Shape shape() const;
    // Data points of patches [first, first + count) for channel c (0..2):
    // out[(p - first) * shape.size() + idx] in the Shape layout. Reads each patch once per call.
    // all3 variant fills three arrays (Y, U, V) from one read.
    void read(uint32_t first, uint32_t count, float* out_c0, float* out_c1, float* out_c2) const;

private:
    const Source& src_;
    const Preprocess& pre_;
    uint32_t m1_, m2_;
};

}  // namespace btfz::io
