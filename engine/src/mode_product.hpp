// Recording of one n-mode product over a batch of tensors (shaders/mode_product*.comp), shared by
// the encoder's projection/reconstruction and the trainer's partial projections.
#pragma once

#include <cstdint>

#include "btfz/engine/context.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

// dst[t] = src[map[2t]] x_j M(map[2t+1]) for t < T, with M the row-padded matrices in `mats` (see
// btfz_shared.h, ModeProductParams). src holds src_tensors tensors of shape s. Picks the vec4 shader
// when the mode's leading extent A is a multiple of 4.
void record_mode_product(Context& ctx, Context::Recorder& rec, const Shape& s, int j, const Buffer& src,
                         uint32_t src_tensors, const Buffer& dst, const Buffer& mats, const Buffer& map, uint32_t T);

}  // namespace btfz::engine
