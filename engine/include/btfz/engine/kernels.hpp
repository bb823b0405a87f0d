// The engine's kernels: projection onto an ensemble, sparse selection with early stopping and
// membership (SparseBTF Algorithm 2). Implementations with one interface, each for both dictionary
// kinds: Vulkan compute (vulkan_kernels.cpp + shaders/), native CPU (native_kernels.cpp) and a plain
// C++ reference (reference_kernels.cpp) for tests.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::engine {

class Context;

// The engine's view of an ensemble of either kind (spec sections 6.3, 6.9) as four mode products on
// the data layout idx = i1 + m1 (i2 + m2 (l + nL v)): separable, rows = atoms = (m1, m2, nL, nV);
// joint angular (joint_rank r), rows (m1, m2, nL nV, 1) and atoms (m1, m2, r, 1): mode 3 is the
// rectangular (nL nV) x r basis J over the pairs j = l + nL v, mode 4 the trivial 1 x 1 identity.
// A core tensor has atoms[0] atoms[1] atoms[2] atoms[3] = Ensemble::core_size() elements, location
// l1 + a1 (l2 + a2 (l3 + a3 l4)); a data point rows[0] ... rows[3] = shape.size().
struct ModeDims {
    uint32_t rows[4] = {0, 0, 0, 0};
    uint32_t atoms[4] = {0, 0, 0, 0};
    uint64_t data_size() const { return uint64_t(rows[0]) * rows[1] * rows[2] * rows[3]; }
    uint64_t core_size() const { return uint64_t(atoms[0]) * atoms[1] * atoms[2] * atoms[3]; }
};
ModeDims mode_dims(const Ensemble& e);
// Dictionary k's mode-j matrix (rows x atoms, column-major) in the ModeDims view; the joint kind's
// mode 4 is a static 1 x 1 identity.
const float* mode_matrix(const Ensemble& e, int j, uint32_t k);

struct EncodeParams {
    uint32_t tau = 64;           // at most tau coefficients per data point
    float epsilon = 1e-5f;       // stop once the error per element is <= epsilon
    bool early_stop = true;      // false: always keep tau (Algorithm 1's selection)
    ErrorModel error_model = ErrorModel::Energy;
    bool keep_all = false;       // also return every dictionary's selection (training needs them)
};

// Algorithm 2's result for one data point.
struct PointCode {
    uint8_t membership = 0;
    std::vector<uint32_t> locations;  // decreasing |value|; equal |value|: lower location first
    std::vector<float> values;
    double error = 0;                 // error per element with the kept coefficients
    std::vector<uint32_t> dict_count;  // per dictionary: coefficients kept (<= tau)
    std::vector<double> dict_error;    // per dictionary: error per element at dict_count
    bool reached = false;              // the chosen dictionary reached epsilon
    // keep_all: per dictionary, its first dict_count[k] coefficients (same order rule).
    std::vector<std::vector<uint32_t>> all_locations;
    std::vector<std::vector<float>> all_values;
};

// Validation of user-facing parameters; throws std::invalid_argument naming parameter and value.
// check_ensemble: K, sizes, finite values; for the joint kind also 1 <= r <= nL nV and orthonormal
// columns of J (max |J^T J - I_r| <= kJointOrthoTolerance: the energy error model relies on it).
constexpr double kJointOrthoTolerance = 0.05;
void check_ensemble(const Ensemble& e);
void check_encode_params(const Ensemble& e, const EncodeParams& p);
// Throws std::invalid_argument naming the data point and element of the first NaN or Inf.
void check_finite(const float* X, uint64_t n_per_point, uint32_t count);

// Membership rule (spec section "Membership"): among dictionaries that reached epsilon, the one with
// the fewest coefficients (ties: least error, then lowest index); if none did, the least error
// (ties: lowest index).
uint32_t choose_membership(const std::vector<uint32_t>& count, const std::vector<double>& error,
                           const std::vector<uint8_t>& reached);

class Kernels {
public:
    virtual ~Kernels() = default;
    virtual std::string name() const = 0;
    // Makes `e` the current ensemble (uploads it, precomputes Gram matrices). Must be called first
    // and again whenever the dictionaries change.
    virtual void set_ensemble(const Ensemble& e) = 0;
    // S[(p * K + k) * C + loc] = (X_p x1 U1k^T x2 U2k^T x3 U3k^T x4 U4k^T)[loc], X_p of N = shape.size()
    // values, C = core_size() (= N for the separable kind; m1 m2 r for the joint kind, ModeDims).
    virtual void project(const float* X, uint32_t count, float* S) = 0;
    // X[p * N + idx] = (S_p x1 U1k x2 U2k x3 U3k x4 U4k)[idx] with k = dict[p], S_p of C values.
    virtual void reconstruct(const float* S, const uint8_t* dict, uint32_t count, float* X) = 0;
    // Algorithm 2 for `count` data points X[p * N ...].
    virtual void encode(const float* X, uint32_t count, const EncodeParams& p, PointCode* out) = 0;
};

std::unique_ptr<Kernels> make_reference_kernels();
// The Vulkan kernels take both kinds (the joint kind as three mode products, ModeDims).
// max_tensors_per_binding: 0 derives the chunking from the device's limits; tests set a small
// number to exercise the chunked and dictionary-group paths on small data.
std::unique_ptr<Kernels> make_vulkan_kernels(Context& ctx, uint32_t max_tensors_per_binding = 0);

// Gram matrices G(j,k) = U(j,k)^T U(j,k) in double, atoms(j) x atoms(j) per k in the ModeDims view
// (separable: the layout of Ensemble::mode; joint: mode 3 r x r, mode 4 a single 1 per k).
std::array<std::vector<double>, 4> gram_matrices(const Ensemble& e);

}  // namespace btfz::engine
