// Dictionary-ensemble training: SparseBTF Algorithm 1 (deterministic annealing over soft
// memberships, orthogonal Procrustes dictionary updates), one colour channel at a time.
//
// The driver (train.cpp) is shared; the per-batch work of lines 9-16 (projection, selection,
// errors, memberships, Z accumulation) runs in a TrainBackend: Vulkan (train_vulkan.cpp) or a
// plain C++ reference (train_reference.cpp) used by the tests at tiny sizes.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::engine {

class Context;

// Scale of the errors e_ik in the membership softmax M[i,k] = softmax_k(-beta e_ik) (line 15) and
// in the free energy. total: e_ik = ||X - X~||_F^2, Algorithm 1 line 11 as written. per_element:
// e_ik / N with N = m1 m2 nL nV (the mean square error), i.e. the same annealing at beta / N.
// Only the memberships and the objective change; min errors stay squared errors.
// Default per_element, a departure from line 11 as written: at the UBO2014 shape (N = 2.28 M)
// total errors are 1e5-1e6, so beta = 0.02 makes M binary at the first iteration; every point
// lands on one dictionary and the other K - 1 keep their random start. Measured on the published
// carpet07 data (btfz bench train --published, 16 train / 8 held-out patches, 8 iterations,
// bench/train_published.md), held-out SNR K = 8 / K = 1: total U 28.56 / 32.38 dB, V 28.93 /
// 32.63 dB; per_element U 32.69 / 32.38 dB, V 34.76 / 32.63 dB. Caveat: in those 8 iterations
// (beta <= 0.04) M stayed uniform (1/K), so that K = 8 is K independent trainings picked per
// point; the split of the data needs beta ~ 1 / (spread of e_ik / N), i.e. more doublings (the
// planted 4x4x6x6 test recovers K = 3, 4 with per_element in 14 rounds, final beta 164).
enum class ErrorScale { total, per_element };
const char* error_scale_name(ErrorScale s);  // "total", "per_element"

struct TrainParams {
    uint32_t K = 8;             // dictionaries
    uint32_t tau = 64;          // coefficients kept per data point and dictionary (line 10)
    float epsilon = 1e-5f;      // recorded with the channel; Algorithm 1 keeps tau always
    uint64_t seed = 1;          // random orthonormal initialisation (line 1)
    // First inverse temperature (line 2 sets 0.01, line 4 doubles it). 0 = derived from the data:
    // beta_start = beta_scale / e0, with e0 the mean min_k error (in error_scale units) of a pass
    // over the training set with the initial dictionaries. The softmax only sees beta times error
    // differences, so a schedule in units of the data's own error is the same schedule whatever
    // the size of a data point or the scale of the data: at beta_scale = 1 a dictionary 10% worse
    // than the best keeps weight exp(-0.1), i.e. M starts near uniform (above the first critical
    // temperature), and every doubling cools it.
    double beta_start = 0;
    double beta_scale = 1.0;
    // Symmetry breaking. In the warm rounds every dictionary sees the same (near-uniform) weights,
    // so they drift to the same fixed point, and an exactly symmetric state never splits when the
    // temperature falls below critical (deterministic annealing's phase transitions need a
    // perturbation). At the start of every round after the first each dictionary is moved by
    // U <- orth(U + perturb * G / sqrt(n)), G standard normal from (seed, round): deterministic,
    // and small against the data (columns move by about `perturb`). 0 disables it.
    double perturb = 0.02;
    ErrorScale error_scale = ErrorScale::per_element;  // see ErrorScale: not line 11 as written
    // Inner loop (lines 5-22): stop when the largest dictionary change
    // max_{k,j} ||U_new - U_old||_F / sqrt(n_j) is below dict_tol, or after max_iterations.
    double dict_tol = 1e-4;
    uint32_t max_iterations = 30;
    // Outer loop (lines 3-23): stop when M is near binary, (1/N_l) ||M - round(M)||_F^2 < binary_tol,
    // or after max_rounds. (The paper writes floor(M); round(M) is what "near binary" means.)
    double binary_tol = 1e-6;
    uint32_t max_rounds = 24;
    // Pairs (point, dictionary) with M[i,k] below this weight do not contribute to Z (their
    // contribution is below float rounding of the sum); the same rule in both backends.
    double weight_floor = 1e-9;
    uint32_t batch = 64;        // data points per backend call (fixed: it also fixes summation order)
    // Dictionary kind (spec section 6.9): 0 separable (four square modes); r in 1..nL nV the joint
    // angular kind, modes m1 x m1, m2 x m2 and one (nL nV) x r basis J with orthonormal columns.
    // Lines 9-20 are unchanged: Z(3,k) is (nL nV) x r and its polar factor has orthonormal columns.
    uint32_t joint_rank = 0;
};

// The training set, read a batch at a time (so its size is bounded by time, not memory).
class TrainingSet {
public:
    virtual ~TrainingSet() = default;
    virtual Shape shape() const = 0;
    virtual uint64_t count() const = 0;
    // Data points [first, first + n): out[(p - first) * N + idx] in the Shape layout.
    virtual void read(uint64_t first, uint32_t n, float* out) = 0;
};

// A training set held in memory (tests, small runs).
class MemoryTrainingSet final : public TrainingSet {
public:
    MemoryTrainingSet(Shape s, std::vector<float> data);
    Shape shape() const override { return shape_; }
    uint64_t count() const override { return count_; }
    void read(uint64_t first, uint32_t n, float* out) override;

private:
    Shape shape_;
    std::vector<float> data_;
    uint64_t count_;
};

class Kernels;

// Data points rebuilt from a sparse representation, for sources that hold coefficients but no RGB
// (e.g. the U and V of an imported SparseBTF release): point i is patch points[i] of `channel`,
// X = S x1 U1 x2 U2 x3 U3 x4 U4 with the dictionary of the patch's membership and S dense from its
// stored coefficients (fp16 values as stored), through kernels->reconstruct. The data lie in the
// file's normalised space, as the coefficients do. Empty `points`: every patch, in order.
// Throws std::invalid_argument when the channel does not match `shape` or is inconsistent.
class SparseChannelTrainingSet final : public TrainingSet {
public:
    SparseChannelTrainingSet(SparseChannel channel, Shape shape, std::unique_ptr<Kernels> kernels,
                             std::vector<uint32_t> points = {});
    ~SparseChannelTrainingSet() override;
    Shape shape() const override { return shape_; }
    uint64_t count() const override { return points_.size(); }
    void read(uint64_t first, uint32_t n, float* out) override;
    uint32_t patch(uint64_t i) const { return points_[i]; }
    const SparseChannel& channel() const { return c_; }

private:
    SparseChannel c_;
    Shape shape_;
    std::unique_ptr<Kernels> k_;
    std::vector<uint32_t> points_;
    std::vector<uint64_t> offset_;  // per patch: index of its first coefficient
};

// The factor applied to e_ik before the softmax: 1 (total) or 1 / N (per_element).
double membership_error_factor(const TrainParams& p, const Shape& s);

// What one pass of lines 6-18 over (part of) the training set accumulates.
struct TrainAccum {
    std::array<std::vector<double>, 4> Z;  // Z(j,k)[r, l] = Z[j][k*n*n + l*n + r] (like Ensemble)
    double free_energy = 0;   // sum_i -(1/beta) log sum_k exp(-beta e_ik): the annealing objective,
                              // e_ik in the units of TrainParams::error_scale
    double min_error = 0;     // sum_i min_k e_ik (squared error, tau coefficients)
    double binary = 0;        // sum_i sum_k (M_ik - round M_ik)^2
    std::vector<double> mass;        // per k: sum_i M_ik
    std::vector<uint64_t> hard;      // per k: points whose largest M is k
    std::vector<uint64_t> confident; // per k: points whose largest M is k and above 1/2
    double entropy = 0;              // sum_i -sum_k M_ik log M_ik / log K (1 uniform, 0 binary)
    uint64_t points = 0;
    uint64_t pairs = 0;              // (point, dictionary) pairs that contributed to Z
    void reset(const Ensemble& e);
    void add(const TrainAccum& o);
};

class TrainBackend {
public:
    virtual ~TrainBackend() = default;
    virtual std::string name() const = 0;
    virtual void set_ensemble(const Ensemble& e) = 0;
    // Lines 9-16 for `count` data points X[p * N ...] at inverse temperature beta, added to acc.
    virtual void accumulate(const float* X, uint32_t count, const TrainParams& p, double beta,
                            TrainAccum& acc) = 0;
};

std::unique_ptr<TrainBackend> make_reference_train_backend();
// force_split: always take the split path (encode, then partial projections), which is otherwise
// only used when one point's K projections exceed a storage binding (tests cover both paths).
// force_per_dictionary: give each dictionary's mode matrices their own buffer and dispatch in the
// trainer's products, which is otherwise only done where a mode's K matrices together exceed a
// binding, as a large joint basis does (tests).
std::unique_ptr<TrainBackend> make_vulkan_train_backend(Context& ctx, bool force_split = false,
                                                        bool force_per_dictionary = false);

// Polar factor of an n x n column-major matrix (line 20): U = Z (Z^T Z)^(-1/2), through a Jacobi
// eigen-decomposition of Z^T Z in double. Directions where Z is rank deficient (atoms no point used)
// are completed from `fallback` (the previous dictionary) so the result is always orthonormal.
// Returns false (U = fallback) when Z is zero.
bool polar_factor(const double* Z, uint32_t n, const float* fallback, std::vector<double>& U);
// The same for an n x c matrix with c <= n (the joint kind's (nL nV) x r mode): U = Z (Z^T Z)^(-1/2)
// has orthonormal columns; Jacobi on the c x c matrix Z^T Z.
bool polar_factor(const double* Z, uint32_t n, uint32_t c, const float* fallback, std::vector<double>& U);

// Where training stands; exactly what a checkpoint holds. Iteration boundaries only.
struct TrainRound {
    double beta = 0;
    uint32_t iterations = 0;
    std::vector<double> objective;   // free energy at the start of each iteration
    std::vector<double> mean_error;  // mean min_k e_ik / N per element, same iterations
    std::vector<double> dict_change; // after each iteration
    double binary = 0;               // (1/N_l) ||M - round M||^2 at the last iteration
    double entropy = 1;              // mean normalised membership entropy at the last iteration
    std::vector<uint64_t> confident; // TrainAccum::confident at the last iteration
};
// Dictionaries "in use" after a round: those holding at least max(1, points / 100) confident
// points (largest M above 1/2). A split is a round where this count grows; train_state_json lists
// them with their beta.
uint32_t dictionaries_in_use(const TrainRound& r, uint64_t points);
struct TrainState {
    Ensemble ensemble;               // current dictionaries (exact floats)
    uint32_t round = 0;              // rounds started (1-based once running)
    uint32_t iteration = 0;          // iterations done in the current round
    double beta = 0;
    bool done = false;
    double seconds = 0;              // training time spent so far
    std::vector<TrainRound> rounds;
    std::vector<double> mass;        // per k at the last iteration
    std::vector<uint64_t> hard;
    uint64_t points = 0;             // training points (for dictionaries_in_use)
};

struct TrainProgress {
    uint32_t round = 0, iteration = 0;
    double beta = 0;
    uint64_t points_done = 0, points_total = 0;
    double mean_error = 0;   // per element, this iteration so far
    double binary = 0;       // (1/points) ||M - round M||^2 so far
    double points_per_s = 0;
    double seconds_left = 0; // for this iteration (the number of iterations is not known ahead)
};

// Summation order of a pass (lines 6-18), fixed by the data alone: the points are cut into
// blocks of kTrainBlockBatches batches of TrainParams::batch points (the last block shorter); each
// batch is summed on its own and added into a fresh accumulator of its block, and the blocks are
// added in block order into a fresh accumulator for the pass. A run on one process does exactly
// this, so a run spread over processes (TrainDistribution) gives bit-identical sums, and hence
// bit-identical dictionaries, whatever the number of processes.
constexpr uint32_t kTrainBlockBatches = 4;
uint64_t train_block_count(uint64_t points, uint32_t batch);  // ceil(points / (batch * kTrainBlockBatches))
// Points [first, last) of blocks [b0, b1).
std::pair<uint64_t, uint64_t> train_block_points(uint64_t b0, uint64_t b1, uint64_t points, uint32_t batch);

// Splitting a pass over several processes (e.g. MPI ranks, pipeline/distributed.hpp). Every
// process runs train() on the same training set and parameters; each computes only the blocks
// `blocks` gives it, and `combine` makes the pass's sum of all blocks, in block order, on every
// process, so every process takes the same Procrustes update. The engine itself knows nothing of
// how the processes talk.
class TrainDistribution {
public:
    virtual ~TrainDistribution() = default;
    // The contiguous range [first, last) of the `total` blocks this process computes. The ranges of
    // all processes partition [0, total).
    virtual std::pair<uint64_t, uint64_t> blocks(uint64_t total) const = 0;
    // Collective. `mine` holds the accumulators of this process's blocks (blocks(total), in order);
    // `sum` comes in reset (zero, shaped for the ensemble) and goes out as the sum of all `total`
    // blocks added in block order: sum.add(block 0), sum.add(block 1), ... Identical on every
    // process. Throws when a process cannot take part.
    virtual void combine(const std::vector<TrainAccum>& mine, uint64_t total, TrainAccum& sum) = 0;
    // Collective: true on every process when `flag` is true on any (a stop request).
    virtual bool any(bool flag) = 0;
};

struct TrainHooks {
    std::function<void(const TrainProgress&)> progress;          // after every batch
    std::function<void(const TrainState&)> checkpoint;           // after every iteration
    // Checked between iterations and batches; with a distribution only at the start of a pass
    // (through distribution->any, so that all processes stop at the same iteration).
    const std::atomic<bool>* stop = nullptr;
    // nullptr: this process computes every block. Progress then counts this process's points.
    TrainDistribution* distribution = nullptr;
};

// Initial state (line 1: seeded random orthonormal dictionaries; line 2). With p.joint_rank > 0
// the joint basis J is random too (seeded); the data version below takes J from the data.
TrainState initial_train_state(const Shape& s, const TrainParams& p);
// The same, and for the joint kind (p.joint_rank > 0) every dictionary's J set to the top
// p.joint_rank eigenvectors of the pair-mode Gram of the training set (pair_mode_basis); U1 and U2
// stay seeded random as line 1 says. The separable kind: exactly initial_train_state(shape, p).
TrainState initial_train_state(TrainingSet& data, const TrainParams& p);

// The r leading eigenvectors (A x r, orthonormal columns, column-major, A = nL nV) of the pair-mode
// Gram G = sum_p X_p(3)^T X_p(3) over the training set, X_p(3) the (m1 m2) x A unfolding of point p
// (column j = pair l + nL v). Exact (Eigen's symmetric eigensolver on G, one pass) while A <=
// kPairGramMax; above it a randomized range finder (seeded; 2 power iterations, r + 16 columns,
// four passes). Throws std::invalid_argument when r is out of 1..A, or std::runtime_error naming the
// memory when the working set would exceed kPairBasisMaxBytes.
constexpr uint32_t kPairGramMax = 4096;
constexpr uint64_t kPairBasisMaxBytes = uint64_t(4) << 30;
std::vector<float> pair_mode_basis(TrainingSet& data, uint32_t r, uint64_t seed);
// A K = 1 joint ensemble fitted to the data by a truncated HOSVD: U1, U2 the eigenvectors of the
// patch-mode Grams (m1 x m1, m2 x m2, all kept), J = pair_mode_basis(data, r). The per-material
// representation of `btfz compress --joint-rank R` without an ensemble.
Ensemble hosvd_joint_ensemble(TrainingSet& data, uint32_t r, uint64_t seed);
// The separable K = 1 HOSVD (spec 6.3): U1..U4 the eigenvectors of the four mode Grams, all kept
// (square, orthonormal). `btfz compress --joint-rank R,0,0` fits it for the channels given 0.
Ensemble hosvd_separable_ensemble(TrainingSet& data);
// Runs Algorithm 1 from `state` until done or hooks.stop. Returns true when finished; false when
// stopped (state is then the last completed iteration, a valid place to resume from).
bool train(TrainingSet& data, const TrainParams& p, TrainBackend& backend, TrainState& state,
           const TrainHooks& hooks = {});

// One iteration of lines 6-21 from `e` (tests): the accumulated statistics and the updated ensemble.
TrainAccum train_iteration(TrainingSet& data, const TrainParams& p, TrainBackend& backend, double beta,
                           Ensemble& e);

// Training metadata as JSON (the ensemble file's training_json; also the checkpoint's state).
std::string train_state_json(const TrainParams& p, const TrainState& s);

// Checkpoint: all channels finished so far plus the running one's state, dictionaries as exact
// float32 (the ensemble file stores fp16, which would not resume to the same result).
struct TrainCheckpoint {
    std::string params_json;                     // the command's parameters (resume checks them)
    std::vector<char> channel_names;             // one per channel started
    std::vector<TrainState> states;
};
void write_train_checkpoint(const std::string& path, const TrainCheckpoint& c);  // atomic
TrainCheckpoint read_train_checkpoint(const std::string& path);

}  // namespace btfz::engine
