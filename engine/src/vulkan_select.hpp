// Sparse selection, error decision and membership on the device (Algorithm 2 after projection).
#pragma once

#include <vector>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"

namespace btfz::engine {

// ||X_p||^2 in double for P points of N floats: the start of every error sum. The host writes each
// value into the upload buffer anyway, so summing there costs nothing extra and is exact enough for
// an error threshold of 1e-5 relative.
std::vector<double> squared_norms(const float* X, uint64_t N, uint32_t P);

class VulkanSelect {
public:
    explicit VulkanSelect(Context& ctx) : ctx_(ctx) {}
    void set_ensemble(const Ensemble& e);
    // Records selection for P points x kg dictionaries k0..k0+kg-1 of projections in S
    // (segment t = p*kg + (k - k0)). With kg < K only the per-dictionary results are meaningful.
    void record(Context::Recorder& rec, const Buffer& S, uint32_t P, const std::vector<double>& norm2,
                const EncodeParams& prm, uint32_t k0 = 0, uint32_t kg = 0);
    // After the recorder was submitted (kg = K): fills out[0..P), membership from the device.
    void collect(uint32_t P, const EncodeParams& prm, PointCode* out);
    // After a group dispatch (P = 1): per-dictionary results of k0..k0+kg-1 into pc, all selections
    // kept; the caller decides membership on the host once every group is in.
    void collect_group(const EncodeParams& prm, uint32_t k0, uint32_t kg, PointCode& pc,
                       std::vector<uint8_t>& reached);

private:
    void ensure(Buffer& b, uint64_t bytes) {
        if (b.size() < bytes) b = Buffer(ctx_, bytes);
    }
    Context& ctx_;
    Ensemble e_;
    Buffer gram_, state_, hist_, cand_, sorted_, delta_, norm_, result_, member_;
};

}  // namespace btfz::engine
