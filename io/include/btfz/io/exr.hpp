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
};

// Writes 32-bit float channels through a temporary file renamed into place.
void write_exr(const std::string& path, const ExrImage& img);

// Reads an EXR that has R, G and B channels (any pixel type, converted to float) into R, G, B order.
// Throws std::runtime_error naming the file when it cannot be read or lacks a channel.
ExrImage read_exr_rgb(const std::string& path);

}  // namespace btfz::io
