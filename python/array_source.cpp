#include "array_source.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace btfz::python {

namespace {
void check_table(const std::vector<Direction>& t, const char* name) {
    if (t.empty()) throw std::invalid_argument(std::string(name) + ": at least one direction is needed");
    const double half_pi = 1.5707963267948966, two_pi = 6.283185307179586;
    for (size_t i = 0; i < t.size(); ++i) {
        const Direction d = t[i];
        // Spec 6.2 (5007): theta in [0, pi/2], |phi| <= 2 pi, both finite.
        if (!std::isfinite(d.theta) || !std::isfinite(d.phi) || d.theta < 0 || d.theta > float(half_pi) ||
            std::fabs(d.phi) > float(two_pi))
            throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) + "] = (theta " + std::to_string(d.theta) +
                                        ", phi " + std::to_string(d.phi) +
                                        ") is outside the upper hemisphere (theta in [0, pi/2], |phi| <= 2 pi) or not finite");
    }
}
}  // namespace

ArraySource::ArraySource(std::vector<float> data, uint32_t width, uint32_t height, std::vector<Direction> lights,
                         std::vector<Direction> views, std::string name)
    : data_(std::move(data)), w_(width), h_(height), lights_(std::move(lights)), views_(std::move(views)), name_(std::move(name)) {
    if (w_ == 0 || h_ == 0) throw std::invalid_argument("the array has no texels");
    check_table(lights_, "lights");
    check_table(views_, "views");
    if (data_.size() != size_t(views_.size()) * lights_.size() * h_ * w_ * 3)
        throw std::invalid_argument("the array holds " + std::to_string(data_.size()) + " floats, the tables and size need " +
                                    std::to_string(size_t(views_.size()) * lights_.size() * h_ * w_ * 3));
    for (size_t i = 0; i < data_.size(); ++i)
        if (!std::isfinite(data_[i]) || data_[i] < 0)
            throw std::invalid_argument("the array's value at flat index " + std::to_string(i) + " is " + std::to_string(data_[i]) +
                                        ": reflectance must be finite and >= 0");
}

void ArraySource::read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const {
    const size_t nL = lights_.size(), nV = views_.size();
    for (uint32_t ty = 0; ty < h; ++ty) {
        // Texels outside the image are the nearest edge texel (source.hpp).
        const size_t y = size_t(std::clamp<int64_t>(y0 + ty, 0, int64_t(h_) - 1));
        for (uint32_t tx = 0; tx < w; ++tx) {
            const size_t x = size_t(std::clamp<int64_t>(x0 + tx, 0, int64_t(w_) - 1));
            for (size_t v = 0; v < nV; ++v)
                for (size_t l = 0; l < nL; ++l) {
                    const float* p = &data_[(((v * nL + l) * h_ + y) * w_ + x) * 3];
                    for (size_t c = 0; c < 3; ++c) out[(((c * nV + v) * nL + l) * h + ty) * w + tx] = p[c];
                }
        }
    }
}

void ArraySource::read_image(uint32_t l, uint32_t v, float* out) const {
    if (l >= lights_.size() || v >= views_.size()) throw std::out_of_range(name_ + ": light/view index out of range");
    const size_t n = size_t(w_) * h_;
    const float* p = &data_[(size_t(v) * lights_.size() + l) * n * 3];
    for (size_t i = 0; i < n; ++i)
        for (size_t c = 0; c < 3; ++c) out[c * n + i] = p[3 * i + c];
}

}  // namespace btfz::python
