// open_source(): the command-line form of every source, and the generic whole-image read.
#include "btfz/io/source.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "btfz/io/bonn_btf.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/image_folder.hpp"
#include "btfz/io/synth_spec.hpp"
#include "btfz/io/synthetic.hpp"

namespace btfz::io {

void Source::read_image(uint32_t l, uint32_t v, float* out) const {
    const uint32_t W = width(), H = height(), nL = uint32_t(lights().size()), nV = uint32_t(views().size());
    if (l >= nL || v >= nV) throw std::runtime_error(describe() + ": light/view index out of range");
    // 8 x 8 blocks: a block of all pairs is 3 * 64 * nL * nV floats (17 MB for UBO2014).
    const uint32_t B = 8;
    std::vector<float> buf(size_t(3) * B * B * nL * nV);
    for (uint32_t by = 0; by < H; by += B)
        for (uint32_t bx = 0; bx < W; bx += B) {
            const uint32_t bw = std::min(B, W - bx), bh = std::min(B, H - by);
            read_rgb(bx, by, bw, bh, buf.data());
            for (int c = 0; c < 3; ++c)
                for (uint32_t ty = 0; ty < bh; ++ty)
                    for (uint32_t tx = 0; tx < bw; ++tx)
                        out[(size_t(c) * H + by + ty) * W + bx + tx] =
                            buf[(((size_t(c) * nV + v) * nL + l) * bh + ty) * bw + tx];
        }
}

std::unique_ptr<Source> open_source(const std::string& spec) {
    if (spec.rfind("synth:", 0) == 0) return std::make_unique<SyntheticSource>(parse_synth_spec(spec));
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::exists(spec, ec)) throw std::runtime_error(spec + ": no such file or folder (and not synth:PRESET)");
    const std::string ext = fs::path(spec).extension().string();
    if (ext == ".btf" || ext == ".BTF") return std::make_unique<BonnBtfSource>(spec);
    if (ext == ".btfz") return std::make_unique<BtfzSource>(spec);
    if (fs::is_directory(spec, ec)) return std::make_unique<ImageFolderSource>(spec);
    throw std::runtime_error(spec + ": not a recognised source (expected .btf, .btfz, an image folder or synth:PRESET)");
}

}  // namespace btfz::io
