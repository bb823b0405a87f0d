// Soft memberships (Algorithm 1, line 15) and the accumulator of one training pass.
#include <algorithm>
#include <cmath>

#include "train_common.hpp"

namespace btfz::engine {

void TrainAccum::reset(const Ensemble& e) {
    for (int j = 0; j < 4; ++j) Z[j].assign(e.mode[j].size(), 0.0);
    free_energy = min_error = binary = 0;
    mass.assign(e.K, 0.0);
    hard.assign(e.K, 0);
    confident.assign(e.K, 0);
    entropy = 0;
    points = pairs = 0;
}

void TrainAccum::add(const TrainAccum& o) {
    for (int j = 0; j < 4; ++j)
        for (size_t i = 0; i < Z[j].size(); ++i) Z[j][i] += o.Z[j][i];
    free_energy += o.free_energy;
    min_error += o.min_error;
    binary += o.binary;
    for (size_t k = 0; k < mass.size(); ++k) {
        mass[k] += o.mass[k];
        hard[k] += o.hard[k];
        confident[k] += o.confident[k];
    }
    entropy += o.entropy;
    points += o.points;
    pairs += o.pairs;
}

const char* error_scale_name(ErrorScale s) { return s == ErrorScale::per_element ? "per_element" : "total"; }

double membership_error_factor(const TrainParams& p, const Shape& s) {
    return p.error_scale == ErrorScale::per_element ? 1.0 / double(s.size()) : 1.0;
}

void soft_memberships(const std::vector<double>& e_raw, double beta, double factor, double* M, TrainAccum& acc) {
    const size_t K = e_raw.size();
    const double raw_min = *std::min_element(e_raw.begin(), e_raw.end());
    std::vector<double> e(K);
    for (size_t k = 0; k < K; ++k) e[k] = e_raw[k] * factor;
    const double emin = *std::min_element(e.begin(), e.end());
    // exp(-beta (e_k - emin)) is in (0, 1] and equals 1 for the best dictionary: no overflow, and the
    // sum is >= 1 so the division is safe. Line 15's form, rearranged.
    double sum = 0;
    for (size_t k = 0; k < K; ++k) {
        M[k] = std::exp(-beta * (e[k] - emin));
        sum += M[k];
    }
    size_t best = 0;
    for (size_t k = 0; k < K; ++k) {
        M[k] /= sum;
        if (M[k] > M[best]) best = k;
        const double r = std::round(M[k]);
        acc.binary += (M[k] - r) * (M[k] - r);
        acc.mass[k] += M[k];
    }
    acc.hard[best] += 1;
    if (M[best] > 0.5) acc.confident[best] += 1;
    if (K > 1) {
        double h = 0;
        for (size_t k = 0; k < K; ++k)
            if (M[k] > 0) h -= M[k] * std::log(M[k]);
        acc.entropy += h / std::log(double(K));
    }
    // Free energy at the optimal M: F_i = -(1/beta) log sum_k exp(-beta e_ik)
    //                                    = emin - (1/beta) log sum_k exp(-beta (e_ik - emin)).
    acc.free_energy += emin - std::log(sum) / beta;
    acc.min_error += raw_min;
    acc.points += 1;
}

EncodeParams training_encode_params(const TrainParams& p) {
    EncodeParams ep;
    ep.tau = p.tau;
    ep.epsilon = 0.f;  // never reached early: Algorithm 1 always keeps tau
    ep.early_stop = false;
    ep.error_model = ErrorModel::Energy;  // dictionaries are orthonormal: Parseval error
    ep.keep_all = true;
    return ep;
}

void point_errors(const PointCode& c, uint64_t N, std::vector<double>& e) {
    e.resize(c.dict_error.size());
    for (size_t k = 0; k < e.size(); ++k) e[k] = std::max(0.0, c.dict_error[k] * double(N));
}

}  // namespace btfz::engine
