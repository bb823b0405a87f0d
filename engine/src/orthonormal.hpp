// Gram-Schmidt, written once: the random orthonormal ensembles (ensemble.cpp), the perturbation of
// training (train.cpp, through orthonormalize) and the completion of rank-deficient polar factors
// (train_polar.cpp) all place columns with these two steps.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

namespace btfz::engine::ortho {

// Modified Gram-Schmidt, two passes (the second cleans the first's rounding): removes from q (n
// values) its components along the unit columns `placed`, and returns the norm left.
inline double project_out(const std::vector<const double*>& placed, uint32_t n, double* q) {
    for (int pass = 0; pass < 2; ++pass)
        for (const double* o : placed) {
            double d = 0;
            for (uint32_t r = 0; r < n; ++r) d += o[r] * q[r];
            for (uint32_t r = 0; r < n; ++r) q[r] -= d * o[r];
        }
    double norm = 0;
    for (uint32_t r = 0; r < n; ++r) norm += q[r] * q[r];
    return std::sqrt(norm);
}

// For a degenerate column: the unit vector e_i with the largest part outside the placed columns
// (one has at least 1/sqrt(n) of it while fewer than n are placed), projected; returns its norm.
// Ties go to the lowest i.
inline double unspanned_unit(const std::vector<const double*>& placed, uint32_t n, double* q) {
    std::vector<double> trial(n);
    double best = -1;
    for (uint32_t e = 0; e < n; ++e) {
        for (uint32_t r = 0; r < n; ++r) trial[r] = r == e ? 1.0 : 0.0;
        const double t = project_out(placed, n, trial.data());
        if (t > best) {
            best = t;
            for (uint32_t r = 0; r < n; ++r) q[r] = trial[r];
        }
    }
    return best;
}

}  // namespace btfz::engine::ortho
