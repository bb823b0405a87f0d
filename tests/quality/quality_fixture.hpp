// Helpers of the quality tests: a Source over arrays in memory and tiny hand-made materials whose
// decoded values are their coefficients (identity dictionaries, no pre-processing).
#pragma once

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/half.hpp"
#include "btfz/io/source.hpp"
#include "btfz/model.hpp"

namespace btfz_quality {

// Linear RGB held in read_image's layout per pair j = l + nL * v: rgb[j][(c * h + y) * w + x].
class ArraySource : public btfz::io::Source {
public:
    ArraySource(uint32_t w, uint32_t h, std::vector<btfz::Direction> l, std::vector<btfz::Direction> v,
                std::vector<std::vector<float>> rgb)
        : w_(w), h_(h), l_(std::move(l)), v_(std::move(v)), rgb_(std::move(rgb)) {}
    uint32_t width() const override { return w_; }
    uint32_t height() const override { return h_; }
    const std::vector<btfz::Direction>& lights() const override { return l_; }
    const std::vector<btfz::Direction>& views() const override { return v_; }
    std::string describe() const override { return "array source"; }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override {
        const uint32_t nL = uint32_t(l_.size()), nV = uint32_t(v_.size());
        for (uint32_t c = 0; c < 3; ++c)
            for (uint32_t v = 0; v < nV; ++v)
                for (uint32_t l = 0; l < nL; ++l)
                    for (uint32_t ty = 0; ty < h; ++ty)
                        for (uint32_t tx = 0; tx < w; ++tx) {
                            const int64_t x = std::clamp<int64_t>(x0 + tx, 0, w_ - 1);
                            const int64_t y = std::clamp<int64_t>(y0 + ty, 0, h_ - 1);
                            out[(((uint64_t(c) * nV + v) * nL + l) * h + ty) * w + tx] =
                                rgb_[l + nL * v][(uint64_t(c) * h_ + y) * w_ + x];
                        }
    }
    void read_image(uint32_t l, uint32_t v, float* out) const override {
        const auto& im = rgb_.at(l + uint32_t(l_.size()) * v);
        std::copy(im.begin(), im.end(), out);
    }

private:
    uint32_t w_, h_;
    std::vector<btfz::Direction> l_, v_;
    std::vector<std::vector<float>> rgb_;
};

// A material of one m1 x m2 patch grid with K = 1 identity dictionaries and no log, YUV or
// normalisation, so the decoded R, G, B of texel (x, y) at pair j are exactly the (fp16) values
// rgb[j][(c * h + y) * w + x]. Every value becomes one coefficient of its patch.
inline btfz::Material identity_material(uint32_t w, uint32_t h, uint32_t m1, uint32_t m2,
                                        const std::vector<btfz::Direction>& lights,
                                        const std::vector<btfz::Direction>& views,
                                        const std::vector<std::vector<float>>& rgb) {
    using namespace btfz;
    Material m;
    m.width = w;
    m.height = h;
    m.m1 = m1;
    m.m2 = m2;
    m.lights = lights;
    m.views = views;
    m.pre.log = false;
    m.pre.yuv = false;
    m.pre.normalize = false;
    m.K = 1;
    m.writer = "btfz quality test";
    m.settings = "{}";
    const Shape s = m.shape();
    const uint32_t nL = uint32_t(lights.size());
    for (uint32_t c = 0; c < 3; ++c) {
        SparseChannel ch;
        ch.name = "RGB"[c];
        ch.tau = uint32_t(s.size());
        ch.ensemble.K = 1;
        ch.ensemble.shape = s;
        for (int j = 0; j < 4; ++j) {
            const uint32_t n = s.dim(j);
            ch.ensemble.mode[j].assign(size_t(n) * n, 0.f);
            for (uint32_t i = 0; i < n; ++i) ch.ensemble.mode[j][size_t(i) * n + i] = 1.f;
        }
        for (uint32_t py = 0; py < m.patches_y(); ++py)
            for (uint32_t px = 0; px < m.patches_x(); ++px) {
                std::vector<std::pair<uint16_t, uint32_t>> coef;  // (value, location)
                for (uint32_t v = 0; v < views.size(); ++v)
                    for (uint32_t l = 0; l < nL; ++l)
                        for (uint32_t i2 = 0; i2 < m2; ++i2)
                            for (uint32_t i1 = 0; i1 < m1; ++i1) {
                                // Edge patches repeat the nearest texel (never decoded).
                                const uint32_t x = std::min(px * m1 + i1, w - 1), y = std::min(py * m2 + i2, h - 1);
                                const float val = rgb[l + nL * v][(uint64_t(c) * h + y) * w + x];
                                if (val != 0.f) coef.push_back({float_to_half(val), uint32_t(s.index(i1, i2, l, v))});
                            }
                std::stable_sort(coef.begin(), coef.end(), [](const auto& a, const auto& b) {
                    return half_to_float(a.first & 0x7fff) > half_to_float(b.first & 0x7fff);
                });
                ch.membership.push_back(0);
                ch.counts.push_back(uint16_t(coef.size()));
                for (const auto& q : coef) {
                    ch.values.push_back(q.first);
                    ch.locations.push_back(q.second);
                }
            }
        m.channels.push_back(std::move(ch));
    }
    return m;
}

}  // namespace btfz_quality
