// Ensemble utilities: seeded random orthonormal dictionaries (Algorithm 1, line 1), a portable
// random generator, and orthonormality measurement.
#pragma once

#include <cstdint>

#include "btfz/model.hpp"

namespace btfz::engine {

// xoshiro256** seeded by splitmix64: identical streams on every platform and compiler.
class Rng {
public:
    explicit Rng(uint64_t seed);
    uint64_t next();
    double uniform();   // [0, 1)
    double normal();    // standard normal (Box-Muller)
private:
    uint64_t s_[4];
    bool has_spare_ = false;
    double spare_ = 0;
};

// K dictionaries of the given shape, each mode an orthonormal matrix from Gram-Schmidt on Gaussian
// columns (double precision). Same seed, same result.
// joint_rank > 0: the joint kind (spec 6.9), modes 1 and 2 as the separable ensemble of the same
// seed, then each dictionary's (nL nV) x r basis J with orthonormal columns.
Ensemble random_orthonormal_ensemble(uint32_t K, const Shape& shape, uint64_t seed, uint32_t joint_rank = 0);

// max over modes and dictionaries of |U^T U - I| (entrywise; the joint kind's J: J^T J - I_r).
double orthonormality_error(const Ensemble& e);

// Orthonormalises an n x n column-major matrix in place (modified Gram-Schmidt, twice for
// stability; a degenerate column is replaced by the next unit vector not yet spanned).
void orthonormalize(double* U, uint32_t n);
// The same for the first `cols` columns of an n-row matrix (cols <= n).
void orthonormalize(double* U, uint32_t n, uint32_t cols);

}  // namespace btfz::engine
