// CPU evaluation of a material (spec sections "Reconstruction" and "Angular interpolation"). This is
// the reference the engine's GPU decode is tested against.
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/model.hpp"

namespace btfz {

class Evaluator {
public:
    explicit Evaluator(const Material& m);  // keeps a reference; precomputes patch offsets
    // Normalised-space value of channel c (index into m.channels) at texel (x, y), sampled light l, view v.
    float value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const;
    bool has_rgb() const;  // all three of Y, U, V (or R, G, B without the colour transform) present
    // Linear RGB at sampled directions. A missing channel counts as 0 in log-YUV (log-RGB) space.
    void rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]) const;
    // Linear RGB at arbitrary directions: Eq. 1 through interp.hpp.
    void rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]) const;
    // Denormalised (log-YUV) value of channel c interpolated between the nearest two lights and views.
    float log_value_at(size_t c, uint32_t x, uint32_t y, Direction light, Direction view) const;

private:
    float log_value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const;
    const Material& m_;
    std::vector<std::vector<uint64_t>> first_;  // per channel: first coefficient of each patch
    int slot_[3] = {-1, -1, -1};                // channel index of Y, U, V (or R, G, B)
};

}  // namespace btfz
