// A .btfz material as a Source: decoded on demand through the format library's Evaluator.
#pragma once

#include <memory>
#include <string>

#include "btfz/evaluate.hpp"
#include "btfz/io/source.hpp"
#include "btfz/model.hpp"

namespace btfz::io {

class BtfzSource : public Source {
public:
    explicit BtfzSource(const std::string& path);  // read_material; FormatError/IoError propagate

    uint32_t width() const override { return m_.width; }
    uint32_t height() const override { return m_.height; }
    const std::vector<Direction>& lights() const override { return m_.lights; }
    const std::vector<Direction>& views() const override { return m_.views; }
    bool has_rgb() const override { return eval_->has_rgb(); }
    std::string describe() const override;
    // Both throw std::runtime_error when the file lacks a channel (RGB needs all three).
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override;
    void read_image(uint32_t l, uint32_t v, float* out) const override;

    const Material& material() const { return m_; }
    const Evaluator& evaluator() const { return *eval_; }
    std::string channel_list() const;  // e.g. "U, V"

private:
    void require_rgb() const;
    std::string path_;
    Material m_;
    std::unique_ptr<Evaluator> eval_;  // refers to m_
};

}  // namespace btfz::io
