// Algorithm 1 driver: deterministic annealing (outer loop, lines 3-4 and 23), dictionary
// iterations (inner loop, lines 5-22) over a streamed training set, Procrustes update (line 20).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/layout.hpp"

namespace btfz::engine {

MemoryTrainingSet::MemoryTrainingSet(Shape s, std::vector<float> data)
    : shape_(s), data_(std::move(data)), count_(s.size() ? data_.size() / s.size() : 0) {
    if (s.size() == 0 || data_.size() % s.size() != 0)
        throw std::invalid_argument("training set: data size is not a multiple of the data point size");
}

void MemoryTrainingSet::read(uint64_t first, uint32_t n, float* out) {
    if (first + n > count_) throw std::out_of_range("training set: points past the end");
    const uint64_t N = shape_.size();
    std::copy(data_.begin() + first * N, data_.begin() + (first + n) * N, out);
}

namespace {

void check_params(const Shape& s, const TrainParams& p) {
    if (p.K < 1 || p.K > layout::kMaxK)
        throw std::invalid_argument("K = " + std::to_string(p.K) + " must be in 1.." + std::to_string(layout::kMaxK));
    const uint64_t pairs = uint64_t(s.nL) * s.nV;
    if (p.joint_rank > pairs)
        throw std::invalid_argument("joint rank = " + std::to_string(p.joint_rank) + " must be in 1.." +
                                    std::to_string(pairs) + " (nL*nV light-view pairs), or 0 for separable");
    const uint64_t core = p.joint_rank ? uint64_t(s.m1) * s.m2 * p.joint_rank : s.size();
    if (p.tau < 1 || p.tau > core)
        throw std::invalid_argument("tau = " + std::to_string(p.tau) + " must be in 1.." + std::to_string(core) +
                                    (p.joint_rank ? " (the core size m1*m2*r)" : " (the data point size)"));
    if (!(p.epsilon >= 0) || !std::isfinite(p.epsilon))
        throw std::invalid_argument("epsilon must be a finite number >= 0");
    if (!(p.beta_start >= 0) || !std::isfinite(p.beta_start))
        throw std::invalid_argument("beta_start = " + std::to_string(p.beta_start) + " must be >= 0 (0: from the data)");
    if (!(p.beta_scale > 0) || !std::isfinite(p.beta_scale))
        throw std::invalid_argument("beta_scale = " + std::to_string(p.beta_scale) + " must be > 0");
    if (!(p.perturb >= 0) || !(p.perturb < 1))
        throw std::invalid_argument("perturb = " + std::to_string(p.perturb) + " must be in [0, 1)");
    if (p.batch < 1) throw std::invalid_argument("batch must be >= 1");
    if (p.max_iterations < 1 || p.max_rounds < 1) throw std::invalid_argument("iteration caps must be >= 1");
}

// One pass of lines 6-18 over the whole training set, in fixed batches and blocks (the summation
// order of kTrainBlockBatches, whatever the backend, the number of threads or of processes). With
// a distribution this process computes its own blocks only and combine() makes the total.
bool accumulate_all(TrainingSet& data, const TrainParams& p, TrainBackend& be, double beta,
                    const Ensemble& e, TrainAccum& acc, const TrainHooks* hooks, const TrainState* st) {
    const uint64_t total = data.count(), N = data.shape().size();
    TrainDistribution* dist = hooks ? hooks->distribution : nullptr;
    const bool stop_now = hooks && hooks->stop && hooks->stop->load();
    if (dist ? dist->any(stop_now) : stop_now) return false;
    const uint64_t blocks = train_block_count(total, p.batch);
    const std::pair<uint64_t, uint64_t> mine = dist ? dist->blocks(blocks) : std::pair<uint64_t, uint64_t>{0, blocks};
    if (mine.first > mine.second || mine.second > blocks)
        throw std::logic_error("training distribution: block range out of bounds");
    const auto [own_first, own_last] = train_block_points(mine.first, mine.second, total, p.batch);
    // With a distribution the blocks are kept for combine(); alone, each is added as it completes
    // (the same order, without holding every block's Z).
    std::vector<TrainAccum> parts(dist ? mine.second - mine.first : 1);
    acc.reset(e);
    std::vector<float> X(uint64_t(p.batch) * N);
    const auto t0 = std::chrono::steady_clock::now();
    double own_min_error = 0, own_binary = 0;
    uint64_t own_points = 0;
    for (uint64_t b = mine.first; b < mine.second; ++b) {
        TrainAccum& blk = parts[dist ? b - mine.first : 0];
        blk.reset(e);
        const auto [b_first, b_last] = train_block_points(b, b + 1, total, p.batch);
        for (uint64_t first = b_first; first < b_last; first += p.batch) {
            if (!dist && hooks && hooks->stop && hooks->stop->load()) return false;
            const uint32_t n = uint32_t(std::min<uint64_t>(p.batch, b_last - first));
            data.read(first, n, X.data());
            // Each batch is summed on its own and then added: the same order for every backend and run.
            TrainAccum part;
            part.reset(e);
            be.accumulate(X.data(), n, p, beta, part);
            blk.add(part);
            own_min_error += part.min_error;
            own_binary += part.binary;
            own_points += part.points;
            if (hooks && hooks->progress && st) {
                const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                const uint64_t done = first + n - own_first, todo = own_last - own_first;
                TrainProgress pr;
                pr.round = st->round;
                pr.iteration = st->iteration + 1;
                pr.beta = beta;
                pr.points_done = done;
                pr.points_total = todo;
                pr.mean_error = own_min_error / (double(own_points) * N);
                pr.binary = own_binary / double(own_points);
                pr.points_per_s = el > 0 ? double(done) / el : 0;
                pr.seconds_left = pr.points_per_s > 0 ? double(todo - done) / pr.points_per_s : 0;
                hooks->progress(pr);
            }
        }
        if (!dist) acc.add(blk);
    }
    if (dist) {
        dist->combine(parts, blocks, acc);
        if (acc.points != total)
            throw std::runtime_error("training distribution: the combined pass holds " + std::to_string(acc.points) +
                                     " points, the training set " + std::to_string(total));
    }
    return true;
}

// Line 20 for every k and j; returns max_{k,j} ||U_new - U_old||_F / sqrt(n_j).
double procrustes_update(const TrainAccum& acc, Ensemble& e) {
    double change = 0;
    std::vector<double> U;
    for (int j = 0; j < e.mode_count(); ++j) {
        // Square n x n, or the joint kind's (nL nV) x r: the change is per column (atom) either way.
        const uint32_t n = e.rows(j), c = e.atoms(j);
        const uint64_t nn = uint64_t(n) * c;
        for (uint32_t k = 0; k < e.K; ++k) {
            float* cur = e.mode[j].data() + k * nn;
            polar_factor(acc.Z[j].data() + k * nn, n, c, cur, U);
            double d = 0;
            for (uint64_t i = 0; i < nn; ++i) {
                const float u = float(U[i]);
                d += (double(u) - cur[i]) * (double(u) - cur[i]);
                cur[i] = u;
            }
            change = std::max(change, std::sqrt(d / c));
        }
    }
    return change;
}

// Symmetry breaking at the start of a round (TrainParams::perturb): U <- orth(U + a G / sqrt(n)).
void perturb_ensemble(Ensemble& e, double a, uint64_t seed, uint32_t round) {
    Rng rng(seed * 0x9E3779B97F4A7C15ull + round);
    std::vector<double> U;
    for (int j = 0; j < e.mode_count(); ++j) {
        const uint32_t n = e.rows(j), c = e.atoms(j);
        const uint64_t nn = uint64_t(n) * c;
        const double sd = a / std::sqrt(double(n));
        for (uint32_t k = 0; k < e.K; ++k) {
            float* cur = e.mode[j].data() + k * nn;
            U.assign(cur, cur + nn);
            for (auto& u : U) u += sd * rng.normal();
            orthonormalize(U.data(), n, c);
            for (uint64_t i = 0; i < nn; ++i) cur[i] = float(U[i]);
        }
    }
}

}  // namespace

uint64_t train_block_count(uint64_t points, uint32_t batch) {
    const uint64_t per = uint64_t(std::max<uint32_t>(batch, 1)) * kTrainBlockBatches;
    return (points + per - 1) / per;
}

std::pair<uint64_t, uint64_t> train_block_points(uint64_t b0, uint64_t b1, uint64_t points, uint32_t batch) {
    const uint64_t per = uint64_t(std::max<uint32_t>(batch, 1)) * kTrainBlockBatches;
    return {std::min(points, b0 * per), std::min(points, b1 * per)};
}

uint32_t dictionaries_in_use(const TrainRound& r, uint64_t points) {
    const uint64_t need = std::max<uint64_t>(1, points / 100);
    uint32_t n = 0;
    for (uint64_t c : r.confident) n += c >= need;
    return n;
}

TrainState initial_train_state(const Shape& s, const TrainParams& p) {
    check_params(s, p);
    TrainState st;
    st.ensemble = random_orthonormal_ensemble(p.K, s, p.seed, p.joint_rank);  // line 1
    st.round = 1;
    st.beta = p.beta_start;  // line 2 (0.01) then line 4 (x2) of the first round
    st.rounds.emplace_back();
    st.rounds.back().beta = st.beta;
    return st;
}

TrainState initial_train_state(TrainingSet& data, const TrainParams& p) {
    TrainState st = initial_train_state(data.shape(), p);
    if (p.joint_rank > 0) {
        if (data.count() == 0) throw std::invalid_argument("training set is empty");
        const std::vector<float> J = pair_mode_basis(data, p.joint_rank, p.seed);
        auto& m = st.ensemble.mode[2];
        for (uint32_t k = 0; k < p.K; ++k) std::copy(J.begin(), J.end(), m.begin() + uint64_t(k) * J.size());
    }
    return st;
}

TrainAccum train_iteration(TrainingSet& data, const TrainParams& p, TrainBackend& be, double beta,
                           Ensemble& e) {
    check_params(data.shape(), p);
    be.set_ensemble(e);
    TrainAccum acc;
    accumulate_all(data, p, be, beta, e, acc, nullptr, nullptr);
    procrustes_update(acc, e);
    return acc;
}

bool train(TrainingSet& data, const TrainParams& p, TrainBackend& be, TrainState& st, const TrainHooks& hooks) {
    check_params(data.shape(), p);
    if (st.ensemble.shape != data.shape() || st.ensemble.K != p.K)
        throw std::invalid_argument("training state does not match the data shape or K");
    if (st.ensemble.joint_rank != p.joint_rank)
        throw std::invalid_argument("training state has joint rank " + std::to_string(st.ensemble.joint_rank) +
                                    ", the parameters " + std::to_string(p.joint_rank));
    if (data.count() == 0) throw std::invalid_argument("training set is empty");
    const uint64_t N = data.shape().size();
    if (st.beta == 0) {
        // beta_start from the data (TrainParams::beta_start = 0): one pass with the initial
        // dictionaries for the mean min_k error, which does not depend on beta.
        const auto t0 = std::chrono::steady_clock::now();
        be.set_ensemble(st.ensemble);
        TrainAccum acc;
        if (!accumulate_all(data, p, be, 1.0, st.ensemble, acc, &hooks, &st)) return false;
        const double e0 = acc.min_error * membership_error_factor(p, data.shape()) / double(std::max<uint64_t>(1, acc.points));
        st.beta = e0 > 0 && std::isfinite(e0) ? p.beta_scale / e0 : 1.0;
        st.rounds.back().beta = st.beta;
        st.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    while (!st.done) {
        const auto t0 = std::chrono::steady_clock::now();
        be.set_ensemble(st.ensemble);
        TrainAccum acc;
        if (!accumulate_all(data, p, be, st.beta, st.ensemble, acc, &hooks, &st)) return false;
        Ensemble next = st.ensemble;
        const double change = procrustes_update(acc, next);
        TrainRound& r = st.rounds.back();
        r.objective.push_back(acc.free_energy);
        r.mean_error.push_back(acc.min_error / (double(acc.points) * N));
        r.dict_change.push_back(change);
        r.binary = acc.binary / double(acc.points);
        r.entropy = acc.entropy / double(acc.points);
        r.confident = acc.confident;
        st.points = acc.points;
        r.iterations += 1;
        st.iteration += 1;
        st.ensemble = std::move(next);
        st.mass = acc.mass;
        st.hard = acc.hard;
        // Line 22: the dictionaries converged (or the inner cap).
        if (change < p.dict_tol || st.iteration >= p.max_iterations) {
            // Line 23: M near binary (measured with this iteration's memberships), or the outer cap.
            if (r.binary < p.binary_tol || st.round >= p.max_rounds) {
                st.done = true;
            } else {
                st.round += 1;
                st.iteration = 0;
                st.beta *= 2;  // line 4
                st.rounds.emplace_back();
                st.rounds.back().beta = st.beta;
                if (p.perturb > 0) perturb_ensemble(st.ensemble, p.perturb, p.seed, st.round);
            }
        }
        st.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (hooks.checkpoint) hooks.checkpoint(st);
    }
    return true;
}

namespace {
std::string num(double v) {
    if (!std::isfinite(v)) return "null";
    char b[40];
    std::snprintf(b, sizeof b, "%.9g", v);
    return b;
}
template <class T>
std::string arr(const std::vector<T>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + num(double(v[i]));
    return s + "]";
}
}  // namespace

std::string train_state_json(const TrainParams& p, const TrainState& s) {
    std::ostringstream o;
    o << "{\"algorithm\":\"SparseBTF Algorithm 1 (deterministic annealing, Procrustes update)\""
      << ",\"K\":" << p.K << ",\"joint_rank\":" << p.joint_rank
      << ",\"kind\":\"" << (p.joint_rank ? "joint" : "separable") << "\",\"tau\":" << p.tau << ",\"epsilon\":" << num(p.epsilon) << ",\"seed\":" << p.seed
      << ",\"beta_start\":" << num(s.rounds.empty() ? p.beta_start : s.rounds[0].beta)
      << ",\"beta_start_from_data\":" << (p.beta_start == 0 ? "true" : "false") << ",\"beta_scale\":" << num(p.beta_scale)
      << ",\"perturb\":" << num(p.perturb) << ",\"error_scale\":\"" << error_scale_name(p.error_scale)
      << "\",\"objective_units\":\""
      << (p.error_scale == ErrorScale::per_element ? "squared error per element" : "squared error per point")
      << "\",\"dict_tol\":" << num(p.dict_tol)
      << ",\"max_iterations\":" << p.max_iterations << ",\"binary_tol\":" << num(p.binary_tol)
      << ",\"max_rounds\":" << p.max_rounds << ",\"weight_floor\":" << num(p.weight_floor)
      << ",\"batch\":" << p.batch << ",\"seconds\":" << num(s.seconds) << ",\"finished\":" << (s.done ? "true" : "false")
      << ",\"rounds\":" << s.rounds.size() << ",\"final_beta\":" << num(s.beta);
    uint32_t iters = 0;
    for (const auto& r : s.rounds) iters += r.iterations;
    o << ",\"iterations\":" << iters << ",\"membership_mass\":" << arr(s.mass)
      << ",\"membership_histogram\":" << arr(s.hard)
      << ",\"membership_confident\":" << arr(s.rounds.empty() ? std::vector<uint64_t>{} : s.rounds.back().confident)
      << ",\"splits\":[";
    uint32_t prev = 1;
    bool first = true;
    for (size_t i = 0; i < s.rounds.size(); ++i) {
        const uint32_t n = dictionaries_in_use(s.rounds[i], s.points);
        if (n > prev) {
            o << (first ? "" : ",") << "{\"round\":" << i + 1 << ",\"beta\":" << num(s.rounds[i].beta)
              << ",\"dictionaries\":" << n << "}";
            first = false;
        }
        prev = std::max(prev, n);
    }
    o << "],\"per_round\":[";
    for (size_t i = 0; i < s.rounds.size(); ++i) {
        const auto& r = s.rounds[i];
        o << (i ? "," : "") << "{\"beta\":" << num(r.beta) << ",\"iterations\":" << r.iterations
          << ",\"objective\":" << arr(r.objective) << ",\"mean_error\":" << arr(r.mean_error)
          << ",\"dict_change\":" << arr(r.dict_change) << ",\"binary\":" << num(r.binary)
          << ",\"entropy\":" << num(r.entropy) << ",\"in_use\":" << dictionaries_in_use(r, s.points) << "}";
    }
    o << "]}";
    return o.str();
}

}  // namespace btfz::engine
