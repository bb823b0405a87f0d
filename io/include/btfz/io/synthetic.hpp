// Built-in synthetic BTFs: procedural heightfield mesostructure shaded with a per-texel normal,
// albedo and a microfacet (GGX) specular lobe, with self-shadowing toward the light and masking /
// parallax toward the view found by marching the heightfield. Every texel region is computed directly
// from (preset, seed, x, y), so any size and any direction set cost memory bounded by the region.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "btfz/io/source.hpp"

namespace btfz::io {

// Preset names: "leather", "fabric", "brushed_metal", "stone".
// SynthParams::scale's range (the parser's and the constructor's check).
constexpr double kSynthScaleMin = 0.25, kSynthScaleMax = 16;
const std::vector<std::string>& synthetic_presets();

struct SynthParams {
    std::string preset = "leather";
    uint32_t width = 64, height = 64;
    std::vector<Direction> lights, views;
    uint64_t seed = 1;
    // The pattern's size in texels relative to the preset's own: the material is evaluated at
    // (x / scale, y / scale), so features (fabric's 8-texel weave period, cells, streaks) are scale
    // times larger; heights stay in texels. A non-integer scale gives a period that is not a whole
    // number of texels, as in a measured material. Finite, in [kSynthScaleMin, kSynthScaleMax].
    double scale = 1;
    bool shadows = true;   // false: no self-shadowing (only for tests that isolate its effect)
};

class SyntheticSource : public Source {
public:
    // Throws std::runtime_error for an unknown preset, a zero size or an invalid direction table.
    explicit SyntheticSource(SynthParams p);
    ~SyntheticSource() override;

    uint32_t width() const override { return p_.width; }
    uint32_t height() const override { return p_.height; }
    const std::vector<Direction>& lights() const override { return p_.lights; }
    const std::vector<Direction>& views() const override { return p_.views; }
    std::string describe() const override;
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override;
    void read_image(uint32_t l, uint32_t v, float* out) const override;

    // Mesostructure height at an integer texel (texel units, in [0, amplitude()]).
    float surface_height(int64_t x, int64_t y) const;
    float amplitude() const;

    struct Preset;  // the preset's procedural description (synthetic.cpp)

private:
    void render(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& ls,
                const std::vector<uint32_t>& vs, float* out) const;
    SynthParams p_;
    const Preset* preset_;
};

}  // namespace btfz::io
