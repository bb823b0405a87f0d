// export: one (light, view) image of any source in a chosen channel and space, as `btfz export`
// writes it: rgb (R, G, B) or one of Y, U, V; linear reflectance, log, or the file's normalised
// space. A .btfz is decoded (its stored channels directly, without the others, where the space
// allows); other sources are read and transformed (spec 8.2 in reverse).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/pipeline/pipeline.hpp"

namespace btfz::pipeline {

struct Image {
    uint32_t width = 0, height = 0, channels = 0;  // 3 (R, G, B) or 1
    std::vector<float> data;                       // planar, rows top to bottom
};

// channel: rgb, Y, U or V; space: linear, log or normalized. Throws ParamError for a light or view
// outside the source's tables or an unknown channel or space, InputError where the source cannot
// give that channel in that space (naming what it holds).
Image export_pair(const io::Source& src, uint32_t light, uint32_t view, const std::string& channel,
                  const std::string& space, const Note& note = {});

}  // namespace btfz::pipeline
