// render: one image of a material, decoded at a sampled pair, at any pair of directions (Eq. 1),
// or on a lit shape seen by an orthographic camera; on the GPU where there is one, else the CPU
// evaluator (format/evaluate.hpp). The same renderer evaluates a source (render_source), so an
// original and its decoded material are rendered identically. The command line's `btfz render`
// and the Python module use it.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::io {
class Source;
}

namespace btfz::pipeline {

struct RenderParams {
    bool sampled = true;                // light/view indices; else light_dir/view_dir (Eq. 1)
    uint32_t light = 0, view = 0;
    Direction light_dir, view_dir;      // radians; with a shape: world frame, z up
    std::string shape;                  // "", plane, sphere or cylinder (needs !sampled)
    uint32_t width = 256, height = 256; // the picture of a shape; else the material's size
    bool cpu = false;                   // the CPU evaluator even where a GPU is present
    std::string device;                 // engine::Backend selector
    // render_source: the most bytes of source images (3 W H floats per light/view pair) held at
    // once; a render that needs more is refused before any image is read.
    uint64_t source_cache_bytes = uint64_t(1) << 30;
    void validate() const;
};

struct RenderResult {
    uint32_t width = 0, height = 0;
    std::vector<float> rgb;       // planar linear R, G, B planes, rows top to bottom
    std::vector<uint8_t> covered; // per pixel: 1 where the image shows the lit surface (all 1 without a shape)
    uint64_t source_pairs = 0;    // render_source: light/view images of the source read
};

// Throws ParamError for bad parameters (a light or view outside the tables names it), InputError
// for a material without all of Y, U and V.
RenderResult render(const Material& m, const RenderParams& p);

// A source at any directions, as a material is decoded there (spec 8.3): the nearest two of the
// source's own light and view directions and their weights wL wV, applied to the source's values
// at those four sampled pairs in the material's interpolation space: log(rgb + log_epsilon) when
// `pre.log` (as Evaluator does on the denormalised log channels; YUV is linear, so it does not
// matter), linear RGB otherwise. Images are read with Source::read_image once per pair touched
// and kept; holding more than `max_cache_bytes` throws InputError naming the sizes.
class SourceEvaluator {
public:
    SourceEvaluator(const io::Source& src, const Preprocess& pre, uint64_t max_cache_bytes = uint64_t(1) << 30);
    uint32_t width() const { return w_; }
    uint32_t height() const { return h_; }
    // Linear RGB at texel (x, y) for a sampled pair, or at any directions (radians, local frame).
    void rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]);
    void rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]);
    // The (light, view) pairs whose images rgb_at at these directions reads (1, 2 or 4).
    std::vector<std::pair<uint32_t, uint32_t>> pairs_at(Direction light, Direction view) const;
    uint64_t image_bytes() const { return 3ull * w_ * h_ * sizeof(float); }
    size_t cached_pairs() const { return cache_.size(); }
    uint64_t max_cache_bytes() const { return max_bytes_; }

private:
    const float* image(uint32_t l, uint32_t v);
    const io::Source& src_;
    bool log_;
    float eps_;
    uint64_t max_bytes_;
    uint32_t w_, h_, nL_;
    std::vector<std::array<float, 3>> lvec_, vvec_;
    std::map<uint64_t, std::vector<float>> cache_;  // key l + nL v
};

// The render of `p` (the same camera, shapes, texel lookup and interpolation as render()) of a
// source, interpolated in `pre`'s space (pass the material's Preprocess to compare with it). The
// pairs a render needs are counted first: above p.source_cache_bytes it throws InputError before
// any image is read.
RenderResult render_source(const io::Source& src, const Preprocess& pre, const RenderParams& p);

// The window of x0..x0+w-1, y0..y0+h-1 of a render (rgb and covered; source_pairs kept), so a
// detail of a large material can be looked at and measured on its own (`btfz render --crop`).
// Throws ParamError ("crop") for an empty window or one that leaves the image.
RenderResult crop(const RenderResult& r, uint32_t x0, uint32_t y0, uint32_t w, uint32_t h);
// crop's check alone, for a caller that refuses a window before rendering.
void check_crop(uint32_t width, uint32_t height, uint32_t x0, uint32_t y0, uint32_t w, uint32_t h);

// Linear-RGB figures of `decoded` against `reference` (same planar layout): SNR, RMSE, and PSNR
// with the reference's largest value as the peak. With `covered` (one byte per pixel), only the
// pixels marked 1 count (a shape's background is black in both).
struct ImageFigures {
    double snr_db = 0, psnr_db = 0, rmse = 0;
};
ImageFigures image_figures(const std::vector<float>& decoded, const std::vector<float>& reference,
                           const std::vector<uint8_t>* covered = nullptr);

}  // namespace btfz::pipeline
