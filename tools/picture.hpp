// Pictures a person can open: tone-mapped sRGB PNG (through libpng) from linear RGB, side-by-side
// panels with an error heatmap and its colour bar, and contact sheets of light/view pairs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace btfz::io {
class Source;
}

namespace btfz::cmd {

// 8-bit RGB picture, rows top to bottom, pixel (x, y) at 3 (y w + x).
struct Picture {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;
    Picture() = default;
    Picture(uint32_t w, uint32_t h, uint8_t fill = 0) : width(w), height(h), rgb(size_t(w) * h * 3, fill) {}
    // Copies `p` with its top-left corner at (x0, y0); parts outside are cut.
    void paste(const Picture& p, uint32_t x0, uint32_t y0);
};

// Each pixel as a k x k block (nearest neighbour), so a 12 x 9 texture is big enough to look at.
Picture upscale(const Picture& p, uint32_t k);

// Writes `p` as an 8-bit RGB PNG, through a temporary renamed into place (no partial file on
// failure). Throws std::runtime_error naming the path.
void write_png(const std::string& path, const Picture& p);

// Writes 8-bit grey pixels (rows top to bottom) as a grey PNG, atomically like write_png.
void write_png_grey(const std::string& path, uint32_t w, uint32_t h, const std::vector<uint8_t>& px);

// True when the path ends in .png (any case).
bool is_png_path(const std::string& path);

// The exposure that maps the 99.5th percentile of the largest RGB component to 1 (1 when that is 0
// or not finite): one bright highlight does not darken the whole picture.
float auto_exposure(const float* planar_rgb, uint64_t texels);

// Linear planar RGB (R plane, G plane, B plane) times `exposure`, clipped to [0, 1], encoded with
// the sRGB transfer function (IEC 61966-2-1) to 8 bits. NaN becomes 0.
Picture tone_map(const float* planar_rgb, uint32_t w, uint32_t h, float exposure);

// |a - b| summed over R, G, B per texel (planar inputs), shown with a black-red-yellow-white ramp
// where white is `scale` or more; `scale` <= 0 picks the largest error.
Picture error_heatmap(const float* a, const float* b, uint32_t w, uint32_t h, float& scale);

// A vertical colour bar of the heatmap ramp, bottom 0, top the scale.
Picture colour_bar(uint32_t w, uint32_t h);

// A grid of light/view pairs of `src`, one tone-mapped thumbnail (about `thumb` pixels) per pair:
// rows are lights, columns views, `grid` of each spread evenly over the tables (ls, vs: the pairs
// chosen); one exposure for the whole sheet, so brightness compares.
Picture contact_sheet(const io::Source& src, uint32_t grid, uint32_t thumb, std::vector<uint32_t>& ls,
                      std::vector<uint32_t>& vs);

}  // namespace btfz::cmd
