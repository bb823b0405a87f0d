// export (pipeline/export.hpp).
#include "btfz/pipeline/export.hpp"

#include "btfz/colour.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

namespace btfz::pipeline {

namespace {

// Values of one (light, view) image in the requested channel and space, from linear RGB.
// space: linear = reflectance; log = log(c + eps); normalized = the per-pair standardisation.
void rgb_to_request(const Preprocess& pre, uint32_t j, bool want_rgb, int ch, const float rgb[3], float* out3) {
    float c[3];
    io::forward_sample(pre, j, rgb, c);
    if (want_rgb) { out3[0] = c[0]; out3[1] = c[1]; out3[2] = c[2]; }
    else out3[0] = c[ch];
}

void export_from_btfz(const io::BtfzSource& src, uint32_t l, uint32_t v, const std::string& channel,
                     const std::string& space, Image& img) {
    const Material& m = src.material();
    const uint32_t W = m.width, H = m.height, nL = uint32_t(m.lights.size());
    const uint32_t j = l + nL * v;
    const size_t plane = size_t(W) * H;
    const bool want_rgb = channel == "rgb";
    // A stored channel in the file's own spaces needs no other channel.
    int stored = -1;
    if (!want_rgb)
        for (size_t c = 0; c < m.channels.size(); ++c)
            if (m.channels[c].name == channel[0] && m.pre.yuv) stored = int(c);
    const bool stored_space = stored >= 0 && (space == "normalized" || (space == "log" && m.pre.log) ||
                                              (space == "linear" && !m.pre.log));
    if (stored_space) {
        if (space == "normalized" && !m.pre.normalize)
            throw InputError(src.describe() + ": the file was not normalised; use --space " +
                                     std::string(m.pre.log ? "log" : "linear"));
        for (uint32_t y = 0; y < H; ++y)
            for (uint32_t x = 0; x < W; ++x) {
                const float val = src.evaluator().value(size_t(stored), x, y, l, v);
                img.data[size_t(y) * W + x] = space == "normalized" ? val : denormalize(m.pre, j, val);
            }
        return;
    }
    if (!src.has_rgb()) {
        std::string hint = stored >= 0 ? " (use --space " + std::string(m.pre.log ? "log" : "linear") + " or normalized)"
                                       : " (use --channel with one of " + src.channel_list() + ")";
        throw InputError(src.describe() + ": holds only channel(s) " + src.channel_list() + "; --channel " +
                                 channel + " --space " + space + " needs all of Y, U and V" + hint);
    }
    if (space == "normalized" && (want_rgb || !m.pre.normalize))
        throw InputError(src.describe() + ": --space normalized is the file's stored channel space: use it with "
                                 "--channel " + src.channel_list());
    Preprocess pre;
    pre.log = space != "linear";
    pre.log_epsilon = m.pre.log_epsilon;
    pre.yuv = !want_rgb;
    pre.normalize = false;
    const int ch = want_rgb ? 0 : int(std::string("YUV").find(channel[0]));
    for (uint32_t y = 0; y < H; ++y)
        for (uint32_t x = 0; x < W; ++x) {
            float rgb[3], o[3];
            src.evaluator().rgb(x, y, l, v, rgb);
            rgb_to_request(pre, j, want_rgb, ch, rgb, o);
            for (size_t c = 0; c < img.channels; ++c) img.data[c * plane + size_t(y) * W + x] = o[c];
        }
}

void export_from_source(const io::Source& src, uint32_t l, uint32_t v, const std::string& channel,
                        const std::string& space, Image& img, const Note& note) {
    const uint32_t W = src.width(), H = src.height(), nL = uint32_t(src.lights().size());
    const size_t plane = size_t(W) * H;
    const bool want_rgb = channel == "rgb";
    io::PreprocessOptions opt;
    opt.log = space != "linear";
    opt.yuv = !want_rgb;
    opt.normalize = space == "normalized";
    if (opt.normalize && note) note("computing per-pair statistics in one pass over " + src.describe());
    const Preprocess pre = io::compute_statistics(src, opt);
    std::vector<float> rgb(3 * plane);
    src.read_image(l, v, rgb.data());
    const int ch = want_rgb ? 0 : int(std::string("YUV").find(channel[0]));
    for (size_t t = 0; t < plane; ++t) {
        const float in[3] = {rgb[t], rgb[plane + t], rgb[2 * plane + t]};
        float o[3];
        rgb_to_request(pre, l + nL * v, want_rgb, ch, in, o);
        for (size_t c = 0; c < img.channels; ++c) img.data[c * plane + t] = o[c];
    }
}
}  // namespace

Image export_pair(const io::Source& src, uint32_t l, uint32_t v, const std::string& channel, const std::string& space,
                  const Note& note) {
    if (channel != "rgb" && channel != "Y" && channel != "U" && channel != "V")
        throw ParamError("channel", "{channel} '" + channel + "': expected rgb, Y, U or V");
    if (space != "linear" && space != "log" && space != "normalized")
        throw ParamError("space", "{space} '" + space + "': expected linear, log or normalized");
    if (l >= src.lights().size())
        throw ParamError("light", "{light} " + std::to_string(l) + " is outside 0.." + std::to_string(src.lights().size() - 1) +
                                      " of " + src.describe());
    if (v >= src.views().size())
        throw ParamError("view", "{view} " + std::to_string(v) + " is outside 0.." + std::to_string(src.views().size() - 1) +
                                     " of " + src.describe());
    Image img;
    img.width = src.width();
    img.height = src.height();
    img.channels = channel == "rgb" ? 3 : 1;
    img.data.assign(size_t(img.channels) * img.width * img.height, 0.f);
    if (const auto* b = dynamic_cast<const io::BtfzSource*>(&src)) export_from_btfz(*b, l, v, channel, space, img);
    else export_from_source(src, l, v, channel, space, img, note);
    return img;
}

}  // namespace btfz::pipeline
