// Float EXR images (planar channels, pixel x, y = texel x, y, row 0 at the top of the data window).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace btfz::io {

struct ExrImage {
    uint32_t width = 0, height = 0;
    std::vector<std::string> channels;  // e.g. R, G, B or Y
    std::vector<float> data;            // data[(c * height + y) * width + x]
    std::vector<std::pair<std::string, std::string>> attributes;  // extra string attributes (written only)
};

// Writes 32-bit float channels through a temporary file renamed into place.
void write_exr(const std::string& path, const ExrImage& img);

// Reads an EXR that has R, G and B channels (any pixel type, converted to float) into R, G, B order.
// Throws std::runtime_error naming the file when it cannot be read or lacks a channel.
ExrImage read_exr_rgb(const std::string& path);

// Reads every channel of an EXR (converted to float), channels in the file's (alphabetical) order.
ExrImage read_exr(const std::string& path);

// Size of an EXR's data window; checks that R, G and B exist. Throws naming the file.
void exr_rgb_size(const std::string& path, uint32_t& width, uint32_t& height);

// Rows [y0, y0 + rows) of an RGB EXR of the expected size into out[(c * rows + y) * width + x].
void read_exr_rgb_rows(const std::string& path, uint32_t width, uint32_t height, uint32_t y0, uint32_t rows,
                       float* out);

}  // namespace btfz::io
