// Private helpers shared by the two training backends (reference and Vulkan).
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"

namespace btfz::engine {

// Algorithm 1 line 15 for one data point: M_k = 1 / sum_b exp(beta (e_k - e_b)) = softmax_k(-beta e_k),
// computed stably by subtracting min_k e_k first, on the errors scaled by `factor`
// (membership_error_factor: 1 or 1/N). Adds the point's free energy (scaled errors), min error
// (unscaled squared error), binary-ness, membership mass and hard assignment to acc.
void soft_memberships(const std::vector<double>& e, double beta, double factor, double* M, TrainAccum& acc);

// Encode parameters of Algorithm 1's selection (line 10): always tau coefficients, every dictionary.
EncodeParams training_encode_params(const TrainParams& p);

// Errors e_ik (line 11) of one point from its encode result: squared error, not per element.
void point_errors(const PointCode& c, uint64_t N, std::vector<double>& e);

}  // namespace btfz::engine
