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

// The general form: the mode has length n_in in the input tensors (dims[] with dims[j] = n_in) and
// n_out in the output (the joint kind's (nL nV) -> r mode and back, spec 6.9); the input tensors
// hold dims[0] dims[1] dims[2] dims[3] floats, the outputs the same with dims[j] replaced by n_out.
// mats holds K row-padded n_in x n_out matrices, M(j, i) = mats[(k n_in + j) m4 + i], m4 = n_out
// rounded up to 4. one_mat: mats holds dictionary `mat_first`'s matrix alone, and only the tensors
// t with map[2t+1] == mat_first are written (one dispatch per dictionary where the K matrices
// together exceed a binding, as a large joint basis J can).
void record_mode_product(Context& ctx, Context::Recorder& rec, const uint32_t dims[4], int j, uint32_t n_out,
                         const Buffer& src, uint32_t src_tensors, const Buffer& dst, const Buffer& mats,
                         const Buffer& map, uint32_t T, bool one_mat = false, uint32_t mat_first = 0);

}  // namespace btfz::engine
