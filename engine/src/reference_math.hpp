// Building blocks of the CPU reference, shared with the trainer's reference iteration.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::engine {

// out[a, i, b] = sum_j in[a, j, b] * M(j, i), tensor viewed as A x n x B (a fastest);
// M(j, i) = U[j + n*i] (projection, U^T applied) or, with transpose, U[i + n*j] (reconstruction).
void ref_mode_product(const double* in, double* out, uint64_t A, uint64_t n, uint64_t B, const float* U,
                      bool transpose);
// All four mode products with dictionary k: projection (inverse = false) or reconstruction.
void ref_transform(const Ensemble& e, uint32_t k, const double* in, double* out, bool inverse);
// The tau locations of largest |S| (ties: lower location first), in that order.
void ref_select_order(const float* S, uint64_t N, uint32_t tau, std::vector<uint32_t>& order);
// Entry (p, q) of the Gram matrix of dictionary k's Kronecker basis (p, q linear locations).
double gram_entry(const std::array<std::vector<double>, 4>& G, const Shape& s, uint32_t k, uint32_t p,
                  uint32_t q);

}  // namespace btfz::engine
