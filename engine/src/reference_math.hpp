// Building blocks of the CPU reference, shared with the trainer's reference iteration.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::engine {

// out[a, i, b] = sum_j in[a, j, b] * M(j, i), input A x n_in x B, output A x n_out x B (a fastest),
// U a rows x atoms column-major matrix: projection (U^T applied): n_in = rows, n_out = atoms,
// M(j, i) = U[j + rows*i]; with transpose (reconstruction, U applied): n_in = atoms, n_out = rows,
// M(j, i) = U[i + rows*j].
void ref_mode_product(const double* in, double* out, uint64_t A, uint64_t n_in, uint64_t n_out, uint64_t B,
                      const float* U, bool transpose);
// All four mode products with dictionary k (ModeDims view, both kinds): projection (inverse = false:
// in holds shape.size() values, out core_size()) or reconstruction (in core_size(), out shape.size()).
// in and out may each hold max(N, C) values; only the first C or N are read/written.
void ref_transform(const Ensemble& e, uint32_t k, const double* in, double* out, bool inverse);
// The tau locations of largest |S| (ties: lower location first), in that order.
void ref_select_order(const float* S, uint64_t N, uint32_t tau, std::vector<uint32_t>& order);
// Entry (p, q) of the Gram matrix of dictionary k's Kronecker basis (p, q core locations; G from
// gram_matrices, atoms x atoms per mode).
double gram_entry(const std::array<std::vector<double>, 4>& G, const Ensemble& e, uint32_t k, uint32_t p,
                  uint32_t q);

}  // namespace btfz::engine
