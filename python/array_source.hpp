// An in-memory BTF source for the pipelines: a numpy array of linear RGB, view x light x height x
// width x 3 (the layout of Material.decode_all), with its light and view direction tables.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/io/source.hpp"

namespace btfz::python {

class ArraySource : public io::Source {
public:
    // data: nV * nL * H * W * 3 floats, data[(((v * nL + l) * H + y) * W + x) * 3 + c]. The
    // directions must satisfy spec section 6.2 (theta in [0, pi/2], |phi| <= 2 pi, finite); throws
    // std::invalid_argument naming the table and index otherwise.
    ArraySource(std::vector<float> data, uint32_t width, uint32_t height, std::vector<Direction> lights,
                std::vector<Direction> views, std::string name);

    uint32_t width() const override { return w_; }
    uint32_t height() const override { return h_; }
    const std::vector<Direction>& lights() const override { return lights_; }
    const std::vector<Direction>& views() const override { return views_; }
    std::string describe() const override { return name_; }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override;
    void read_image(uint32_t l, uint32_t v, float* out) const override;

private:
    std::vector<float> data_;
    uint32_t w_, h_;
    std::vector<Direction> lights_, views_;
    std::string name_;
};

}  // namespace btfz::python
