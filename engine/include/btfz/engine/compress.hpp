// Compression stage: patch batches in, sparse channels out (Algorithm 2 over a whole material).
// Knows nothing of sources or files; the caller supplies patches through PatchReader.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <vector>

#include "btfz/engine/kernels.hpp"
#include "btfz/model.hpp"

namespace btfz::engine {

// Fills the data points of patches [first, first + count) of every requested channel slot:
// out[slot] points to count * N floats (nullptr for slots not requested).
using PatchReader = std::function<void(uint32_t first, uint32_t count, float* const out[3])>;

// Reads patches [0, patch_count) batch by batch into buffers of batch * N floats for the requested
// slots (slot_used[s]) and calls body(first, n, out) after each read (out[s] nullptr for slots not
// requested). The one loop of every pass over a material's patches.
void for_each_patch_batch(const PatchReader& read, const std::array<bool, 3>& slot_used, uint64_t N,
                          uint32_t patch_count, uint32_t batch,
                          const std::function<void(uint32_t first, uint32_t n, float* const out[3])>& body);

struct ChannelPlan {
    char name = 'Y';
    uint32_t slot = 0;        // 0, 1, 2 in the PatchReader's outputs
    Ensemble ensemble;        // dictionaries to encode with (full precision where available)
    EncodeParams params;
    bool ensemble_is_fp16 = false;  // recorded in the file (SparseChannel::encoded_with_fp16)
};

struct CompressProgress {
    uint32_t patches_done = 0, patch_count = 0;
    double seconds = 0;
    double mean_error = 0;  // over channels and patches so far, per element
};

// Per channel: mean error and mean energy per element over all patches (normalised space), so
// SNR = 10 log10(energy / error); and how many patches reached epsilon.
struct ChannelQuality {
    double mean_error = 0, mean_energy = 0;
    uint32_t reached = 0;
};

// Receives the coded patches [first, first + n) of every planned channel after each batch, in
// plan order: `coded[c]` holds only those patches' streams (membership, counts, locations, values)
// besides the channel record; the sink may move them away.
using PatchSink = std::function<void(uint32_t first, uint32_t n, std::vector<SparseChannel>& coded)>;

// Encodes every patch of every planned channel. Batches of `batch` patches are read once and encoded
// channel by channel, so memory is bounded by batch * N * (channels + K) floats.
// make_kernels gives one kernel set per channel, so each keeps its dictionaries uploaded.
std::vector<SparseChannel> compress_patches(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                            uint32_t patch_count, const Shape& shape,
                                            const PatchReader& read, const std::vector<ChannelPlan>& plan,
                                            uint32_t batch,
                                            const std::function<void(const CompressProgress&)>& progress = {},
                                            std::vector<ChannelQuality>* quality = nullptr,
                                            const PatchSink& sink = {});
// With a sink the streams go to it batch by batch and the returned channels carry only their
// records (name, tau, epsilon, error model, ensemble), so memory is bounded by the batch.

}  // namespace btfz::engine
