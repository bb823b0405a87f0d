// Sparse selection, error decision and membership on the device (Algorithm 2 after projection).
#pragma once

#include <vector>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"

namespace btfz::engine {

class VulkanSelect {
public:
    explicit VulkanSelect(Context& ctx) : ctx_(ctx) {}
    void set_ensemble(const Ensemble& e);
    // Records selection for P points x K dictionaries of projections in S (segment t = p*K + k).
    void record(Context::Recorder& rec, const Buffer& S, uint32_t P, const std::vector<double>& norm2,
                const EncodeParams& prm);
    // After the recorder was submitted: fills out[0..P).
    void collect(uint32_t P, const EncodeParams& prm, PointCode* out);

private:
    void ensure(Buffer& b, uint64_t bytes) {
        if (b.size() < bytes) b = Buffer(ctx_, bytes);
    }
    Context& ctx_;
    Ensemble e_;
    Buffer gram_, state_, hist_, cand_, sorted_, delta_, norm_, result_, member_;
};

}  // namespace btfz::engine
