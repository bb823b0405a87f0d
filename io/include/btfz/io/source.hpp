// BTF sources: RGB reflectance rho(x, y, light, view) read region by region, never whole.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::io {

// A measured or synthetic BTF. Implementations must be safe to call read_rgb() on from one thread
// at a time and must keep memory bounded independent of width x height.
class Source {
public:
    virtual ~Source() = default;
    virtual uint32_t width() const = 0;
    virtual uint32_t height() const = 0;
    virtual const std::vector<Direction>& lights() const = 0;
    virtual const std::vector<Direction>& views() const = 0;
    // Which colour channels exist (a .btfz with only U and V has no RGB).
    virtual bool has_rgb() const { return true; }
    // Human-readable description (file name or synth preset and parameters).
    virtual std::string describe() const = 0;

    // Linear RGB reflectance of texels [x0, x0 + w) x [y0, y0 + h), all lights and views.
    // Texels outside the image are clamped to the nearest edge texel (edge patches).
    // out has 3 * w * h * nL * nV floats, layout:
    //   out[(((c * nV + v) * nL + l) * h + ty) * w + tx]      c = 0 R, 1 G, 2 B
    // For w = m1 and h = m2 the block of channel c is exactly one data point in the Shape layout.
    virtual void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const = 0;

    // The whole image of one (light, view) pair: out has 3 * width * height floats,
    // out[(c * height + y) * width + x]. The default reads small blocks through read_rgb(), so it
    // costs a full pass; sources that can address one pair directly override it.
    virtual void read_image(uint32_t l, uint32_t v, float* out) const;
};

// Opens a source from its command-line form: a Bonn .btf file, an image folder (EXR per
// light/view pair plus btfz-images.json), a .btfz file (decoded), or
// "synth:PRESET[,size=64|64x48][,sampling=ubo2014|small|rings:N][,seed=S]".
// Throws std::runtime_error naming the path/key and what is wrong.
std::unique_ptr<Source> open_source(const std::string& spec);

// The UBO2014 direction set (151 directions), phi in (-pi, pi].
std::vector<Direction> ubo2014_directions();

}  // namespace btfz::io
