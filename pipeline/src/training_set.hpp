// The training set of pipeline::train: the patches of several sources as one engine::TrainingSet.
#pragma once

#include <algorithm>
#include <memory>
#include <utility>
#include <vector>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

namespace btfz::pipeline {

// The stored channel `name` of a coefficient-only source, or nullptr.
inline const SparseChannel* find_channel(const io::BtfzSource& b, char name) {
    for (const auto& c : b.material().channels)
        if (c.name == name) return &c;
    return nullptr;
}

struct TrainingInput {
    std::shared_ptr<io::Source> src;
    Preprocess pre;
    std::unique_ptr<io::PatchStream> stream;  // RGB sources
    const io::BtfzSource* coded = nullptr;    // sources with coefficients only (no RGB)
};

// The training set of one channel: patches of several sources, optionally an evenly spaced subset,
// held in memory when small enough and otherwise re-read from the sources batch by batch. The
// patch reader is chosen per source: RGB sources are cut into patches and normalised with their
// own statistics, as compress does; a .btfz without RGB (e.g. an imported SparseBTF release with
// only U and V) has each patch rebuilt from its stored coefficients and dictionaries, in the
// file's own normalised space (engine::SparseChannelTrainingSet).
class SourcesTrainingSet final : public engine::TrainingSet {
public:
    using Input = TrainingInput;
    // cached: the points [first, last) held in memory when they fit cache_bytes (a rank of an MPI
    // job caches only the points of its own blocks); {0, 0}: all points.
    SourcesTrainingSet(std::vector<Input>& in, std::vector<std::pair<uint32_t, uint32_t>> points, Shape s,
                       int channel, uint64_t cache_bytes, const engine::Backend& dev,
                       std::pair<uint64_t, uint64_t> cached = {0, 0})
        : in_(in), points_(std::move(points)), shape_(s), channel_(channel), rebuilt_(in.size()) {
        for (size_t i = 0; i < in_.size(); ++i)
            if (in_[i].coded) {
                // Either kind (spec 6.3, 6.9) is rebuilt on the backend's kernels.
                const SparseChannel& ch = *find_channel(*in_[i].coded, "YUV"[channel]);
                rebuilt_[i] = std::make_unique<engine::SparseChannelTrainingSet>(ch, s, dev.make_kernels());
            }
        if (cached.first == 0 && cached.second == 0) cached = {0, points_.size()};
        cached.second = std::min<uint64_t>(cached.second, points_.size());
        cached.first = std::min(cached.first, cached.second);
        const uint64_t n = cached.second - cached.first;
        if (n > 0 && n * s.size() * 4 <= cache_bytes) {
            cache_first_ = cached.first;
            cache_count_ = n;
            cache_.resize(n * s.size());
            fetch(cache_first_, uint32_t(n), cache_.data());
        }
    }
    Shape shape() const override { return shape_; }
    uint64_t count() const override { return points_.size(); }
    void read(uint64_t first, uint32_t n, float* out) override {
        const uint64_t N = shape_.size();
        if (!cache_.empty() && first >= cache_first_ && first + n <= cache_first_ + cache_count_) {
            const uint64_t o = first - cache_first_;
            std::copy(cache_.begin() + o * N, cache_.begin() + (o + n) * N, out);
            return;
        }
        fetch(first, n, out);
    }

private:
    void fetch(uint64_t first, uint32_t n, float* out) {
        const uint64_t N = shape_.size();
        for (uint32_t i = 0; i < n; ++i) {
            const auto [s, p] = points_[first + i];
            if (rebuilt_[s]) {
                rebuilt_[s]->read(p, 1, out + i * N);
                continue;
            }
            float* o[3] = {nullptr, nullptr, nullptr};
            o[channel_] = out + i * N;
            in_[s].stream->read(p, 1, o[0], o[1], o[2]);
        }
    }
    std::vector<Input>& in_;
    std::vector<std::pair<uint32_t, uint32_t>> points_;
    Shape shape_;
    int channel_;
    std::vector<std::unique_ptr<engine::SparseChannelTrainingSet>> rebuilt_;  // per input, coded ones
    std::vector<float> cache_;
    uint64_t cache_first_ = 0, cache_count_ = 0;
};

}  // namespace btfz::pipeline
