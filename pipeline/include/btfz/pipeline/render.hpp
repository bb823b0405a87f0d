// render: one image of a material, decoded at a sampled pair, at any pair of directions (Eq. 1),
// or on a lit shape seen by an orthographic camera; on the GPU where there is one, else the CPU
// evaluator (format/evaluate.hpp). The command line's `btfz render` and the Python module use it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::pipeline {

struct RenderParams {
    bool sampled = true;                // light/view indices; else light_dir/view_dir (Eq. 1)
    uint32_t light = 0, view = 0;
    Direction light_dir, view_dir;      // radians; with a shape: world frame, z up
    std::string shape;                  // "", plane, sphere or cylinder (needs !sampled)
    uint32_t width = 256, height = 256; // the picture of a shape; else the material's size
    bool cpu = false;                   // the CPU evaluator even where a GPU is present
    std::string device;                 // engine::Backend selector
    void validate() const;
};

struct RenderResult {
    uint32_t width = 0, height = 0;
    std::vector<float> rgb;  // planar linear R, G, B planes, rows top to bottom
};

// Throws ParamError for bad parameters (a light or view outside the tables names it), InputError
// for a material without all of Y, U and V.
RenderResult render(const Material& m, const RenderParams& p);

// Linear-RGB figures of `decoded` against `reference` (same planar layout): SNR, RMSE, and PSNR
// with the reference's largest value as the peak.
struct ImageFigures {
    double snr_db = 0, psnr_db = 0, rmse = 0;
};
ImageFigures image_figures(const std::vector<float>& decoded, const std::vector<float>& reference);

}  // namespace btfz::pipeline
