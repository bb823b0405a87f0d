// Image folders: one RGB float EXR per (light, view) pair and an index btfz-images.json:
//   { "format": "btfz-images", "version": 1, "width": W, "height": H,
//     "lights": [{"theta": t, "phi": p}, ...], "views": [...],          (radians)
//     "images": [{"light": l, "view": v, "file": "name.exr"}, ...] }   (every pair exactly once)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/io/source.hpp"

namespace btfz::io {

constexpr const char* kImageIndexName = "btfz-images.json";

class ImageFolderSource : public Source {
public:
    // Reads and checks the index and the header of every image (exists, RGB, size); throws
    // std::runtime_error naming the file and key.
    explicit ImageFolderSource(const std::string& dir);

    uint32_t width() const override { return width_; }
    uint32_t height() const override { return height_; }
    const std::vector<Direction>& lights() const override { return lights_; }
    const std::vector<Direction>& views() const override { return views_; }
    std::string describe() const override;
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override;
    void read_image(uint32_t l, uint32_t v, float* out) const override;

    const std::string& file(uint32_t l, uint32_t v) const { return files_[size_t(v) * lights_.size() + l]; }

private:
    std::string dir_;
    uint32_t width_ = 0, height_ = 0;
    std::vector<Direction> lights_, views_;
    std::vector<std::string> files_;  // full paths, index l + nL * v
    // Rows [band_y0_, band_y0_ + band_rows_) of every image, kept while successive patches read the same
    // rows; only used when it fits kBandBudget bytes (1.25 GiB).
    mutable uint32_t band_y0_ = 0, band_rows_ = 0;
    mutable std::vector<float> band_;
};

// Writes every (light, view) image of a source as <dir>/l%03u_v%03u.exr plus the index. The folder is
// built under a temporary name and renamed into place; `dir` must not exist.
void write_image_folder(const Source& src, const std::string& dir);

}  // namespace btfz::io
