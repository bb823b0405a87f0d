// .btfz materials as a Source (decoded through btfz::Evaluator, texel by texel).
#include "btfz/io/btfz_source.hpp"

#include <algorithm>
#include <stdexcept>

#include "btfz/format.hpp"

namespace btfz::io {

BtfzSource::BtfzSource(const std::string& path) : path_(path), m_(read_material(path)) {
    eval_ = std::make_unique<Evaluator>(m_);
}

std::string BtfzSource::channel_list() const {
    std::string s;
    for (const auto& c : m_.channels) s += (s.empty() ? "" : ", ") + std::string(1, c.name);
    return s;
}

std::string BtfzSource::describe() const {
    return path_ + " (.btfz, " + std::to_string(m_.width) + "x" + std::to_string(m_.height) + " texels, " +
           std::to_string(m_.lights.size()) + " lights x " + std::to_string(m_.views.size()) + " views, channels " +
           channel_list() + ")";
}

void BtfzSource::require_rgb() const {
    if (!eval_->has_rgb())
        throw std::runtime_error(path_ + ": holds only channel(s) " + channel_list() +
                                 ", so it has no RGB (all three of Y, U, V are needed)");
}

void BtfzSource::read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const {
    require_rgb();
    const uint32_t nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    const size_t plane = size_t(w) * h;
    for (uint32_t v = 0; v < nV; ++v)
        for (uint32_t l = 0; l < nL; ++l)
            for (uint32_t ty = 0; ty < h; ++ty)
                for (uint32_t tx = 0; tx < w; ++tx) {
                    const uint32_t x = uint32_t(std::clamp<int64_t>(x0 + tx, 0, m_.width - 1));
                    const uint32_t y = uint32_t(std::clamp<int64_t>(y0 + ty, 0, m_.height - 1));
                    float rgb[3];
                    eval_->rgb(x, y, l, v, rgb);
                    for (int c = 0; c < 3; ++c)
                        out[((size_t(c) * nV + v) * nL + l) * plane + size_t(ty) * w + tx] = rgb[c];
                }
}

void BtfzSource::read_image(uint32_t l, uint32_t v, float* out) const {
    require_rgb();
    if (l >= m_.lights.size() || v >= m_.views.size()) throw std::runtime_error(path_ + ": light/view index out of range");
    const size_t plane = size_t(m_.width) * m_.height;
    for (uint32_t y = 0; y < m_.height; ++y)
        for (uint32_t x = 0; x < m_.width; ++x) {
            float rgb[3];
            eval_->rgb(x, y, l, v, rgb);
            for (int c = 0; c < 3; ++c) out[c * plane + size_t(y) * m_.width + x] = rgb[c];
        }
}

}  // namespace btfz::io
