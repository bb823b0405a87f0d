// Training data rebuilt from stored coefficients (SparseChannelTrainingSet, train.hpp): for files
// that carry a channel's sparse representation but no RGB values to cut patches from.
#include <algorithm>
#include <stdexcept>
#include <string>

#include "btfz/engine/kernels.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/half.hpp"

namespace btfz::engine {

SparseChannelTrainingSet::SparseChannelTrainingSet(SparseChannel channel, Shape shape, std::unique_ptr<Kernels> kernels,
                                                   std::vector<uint32_t> points)
    : c_(std::move(channel)), shape_(shape), k_(std::move(kernels)), points_(std::move(points)) {
    const std::string who = std::string("channel ") + c_.name + ": ";
    if (!k_) throw std::invalid_argument(who + "no kernels to rebuild data points with");
    if (c_.ensemble.shape != shape_)
        throw std::invalid_argument(who + "the ensemble's shape differs from the data point shape");
    const uint64_t P = c_.counts.size();
    if (c_.membership.size() != P) throw std::invalid_argument(who + "membership and counts differ in length");
    offset_.resize(P + 1, 0);
    for (uint64_t p = 0; p < P; ++p) {
        if (c_.membership[p] >= c_.ensemble.K)
            throw std::invalid_argument(who + "patch " + std::to_string(p) + " has membership " +
                                        std::to_string(c_.membership[p]) + " >= K");
        offset_[p + 1] = offset_[p] + c_.counts[p];
    }
    if (c_.locations.size() != offset_[P] || c_.values.size() != offset_[P])
        throw std::invalid_argument(who + "the counts do not sum to the number of coefficients");
    const uint64_t C = c_.ensemble.core_size();
    for (uint32_t l : c_.locations)
        if (l >= C) throw std::invalid_argument(who + "location " + std::to_string(l) + " is past the core tensor");
    if (points_.empty()) {
        points_.resize(P);
        for (uint64_t p = 0; p < P; ++p) points_[p] = uint32_t(p);
    }
    for (uint32_t p : points_)
        if (p >= P) throw std::invalid_argument(who + "patch " + std::to_string(p) + " does not exist");
    k_->set_ensemble(c_.ensemble);
}

SparseChannelTrainingSet::~SparseChannelTrainingSet() = default;

void SparseChannelTrainingSet::read(uint64_t first, uint32_t n, float* out) {
    if (first + n > points_.size()) throw std::out_of_range("training set: points past the end");
    const uint64_t N = shape_.size(), C = c_.ensemble.core_size();
    constexpr uint32_t kChunk = 4;  // dense S of a few points at a time (9 MB each at the UBO2014 shape)
    std::vector<float> S;
    std::vector<uint8_t> dict;
    for (uint32_t i0 = 0; i0 < n; i0 += kChunk) {
        const uint32_t m = std::min(kChunk, n - i0);
        S.assign(uint64_t(m) * C, 0.f);
        dict.resize(m);
        for (uint32_t i = 0; i < m; ++i) {
            const uint32_t p = points_[first + i0 + i];
            dict[i] = c_.membership[p];
            for (uint64_t c = offset_[p]; c < offset_[p + 1]; ++c)
                S[i * C + c_.locations[c]] += half_to_float(c_.values[c]);
        }
        k_->reconstruct(S.data(), dict.data(), m, out + uint64_t(i0) * N);
    }
}

}  // namespace btfz::engine
