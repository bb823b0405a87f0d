// Compression stage: drives Algorithm 2 over all patches of a material, channel by channel.
#include "btfz/engine/compress.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "btfz/half.hpp"

namespace btfz::engine {

void for_each_patch_batch(const PatchReader& read, const std::array<bool, 3>& slot_used, uint64_t N,
                          uint32_t patch_count, uint32_t batch,
                          const std::function<void(uint32_t first, uint32_t n, float* const out[3])>& body) {
    if (batch == 0) throw std::invalid_argument("batch = 0 patches");
    std::vector<float> buf[3];
    for (int s = 0; s < 3; ++s)
        if (slot_used[s]) buf[s].resize(uint64_t(batch) * N);
    for (uint32_t first = 0; first < patch_count; first += batch) {
        const uint32_t n = std::min(batch, patch_count - first);
        float* const ptrs[3] = {buf[0].empty() ? nullptr : buf[0].data(), buf[1].empty() ? nullptr : buf[1].data(),
                                buf[2].empty() ? nullptr : buf[2].data()};
        read(first, n, ptrs);
        body(first, n, ptrs);
    }
}

std::vector<SparseChannel> compress_patches(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                            uint32_t patch_count, const Shape& shape,
                                            const PatchReader& read, const std::vector<ChannelPlan>& plan,
                                            uint32_t batch,
                                            const std::function<void(const CompressProgress&)>& progress,
                                            std::vector<ChannelQuality>* quality, const PatchSink& sink) {
    if (batch == 0) throw std::invalid_argument("batch = 0 patches");
    const uint64_t N = shape.size();
    std::vector<SparseChannel> out(plan.size());
    for (size_t c = 0; c < plan.size(); ++c) {
        if (plan[c].ensemble.shape != shape)
            throw std::invalid_argument(std::string("channel ") + plan[c].name + ": dictionaries of shape " +
                                        std::to_string(plan[c].ensemble.shape.m1) + "x" +
                                        std::to_string(plan[c].ensemble.shape.m2) + "x" +
                                        std::to_string(plan[c].ensemble.shape.nL) + "x" +
                                        std::to_string(plan[c].ensemble.shape.nV) + " do not match data points " +
                                        std::to_string(shape.m1) + "x" + std::to_string(shape.m2) + "x" +
                                        std::to_string(shape.nL) + "x" + std::to_string(shape.nV));
        check_encode_params(plan[c].ensemble, plan[c].params);
        if (plan[c].slot > 2) throw std::invalid_argument("channel slot > 2");
        SparseChannel& s = out[c];
        s.name = plan[c].name;
        s.tau = plan[c].params.tau;
        s.epsilon = plan[c].params.epsilon;
        s.error_model = plan[c].params.error_model;
        s.encoded_with_fp16 = plan[c].ensemble_is_fp16;
        s.ensemble = plan[c].ensemble;
        if (!sink) {
            s.membership.reserve(patch_count);
            s.counts.reserve(patch_count);
        }
    }
    std::vector<std::unique_ptr<Kernels>> kernels;
    for (const auto& p : plan) {
        kernels.push_back(make_kernels());
        kernels.back()->set_ensemble(p.ensemble);
    }
    std::array<bool, 3> used{false, false, false};
    for (const auto& p : plan) used[p.slot] = true;
    std::vector<PointCode> codes(batch);
    std::vector<ChannelQuality> q(plan.size());
    const auto t0 = std::chrono::steady_clock::now();
    double err_sum = 0;
    uint64_t err_n = 0;
    for_each_patch_batch(read, used, N, patch_count, batch, [&](uint32_t first, uint32_t n, float* const ptrs[3]) {
        for (size_t c = 0; c < plan.size(); ++c) {
            kernels[c]->encode(ptrs[plan[c].slot], n, plan[c].params, codes.data());
            SparseChannel& s = out[c];
            for (uint32_t i = 0; i < n; ++i) {
                s.membership.push_back(codes[i].membership);
                s.counts.push_back(uint16_t(codes[i].locations.size()));
                s.locations.insert(s.locations.end(), codes[i].locations.begin(), codes[i].locations.end());
                for (float v : codes[i].values) s.values.push_back(float_to_half(v));
                err_sum += codes[i].error;
                ++err_n;
                q[c].mean_error += codes[i].error / patch_count;
                q[c].reached += codes[i].reached ? 1 : 0;
                const float* x = ptrs[plan[c].slot] + uint64_t(i) * N;
                double e = 0;
                for (uint64_t j = 0; j < N; ++j) e += double(x[j]) * x[j];
                q[c].mean_energy += e / double(N) / patch_count;
            }
        }
        if (sink) {
            sink(first, n, out);
            for (auto& s : out) {
                s.membership.clear();
                s.counts.clear();
                s.locations.clear();
                s.values.clear();
            }
        }
        if (progress) {
            CompressProgress pr;
            pr.patches_done = first + n;
            pr.patch_count = patch_count;
            pr.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            pr.mean_error = err_n ? err_sum / double(err_n) : 0;
            progress(pr);
        }
    });
    if (quality) *quality = q;
    return out;
}

}  // namespace btfz::engine
