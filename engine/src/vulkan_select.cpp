// Device side of Algorithm 2 after projection: radix select of the tau largest |s| per segment,
// ordering, error accumulation with early stopping, and membership. See shaders/select_*.comp.
// A segment is one core tensor of C = Ensemble::core_size() coefficients (C = N for the separable
// kind, m1 m2 r for the joint kind); errors and epsilon are per data element, over N.
#include "vulkan_select.hpp"

#include <cmath>
#include <cstring>

#include "btfz_shared.h"

namespace btfz::engine {

namespace {
uint32_t div_up(uint64_t a, uint64_t b) { return uint32_t((a + b - 1) / b); }
}  // namespace

std::vector<double> squared_norms(const float* X, uint64_t N, uint32_t P) {
    std::vector<double> out(P, 0.0);
    for (uint32_t p = 0; p < P; ++p) {
        const float* x = X + uint64_t(p) * N;
        double s = 0;
        for (uint64_t i = 0; i < N; ++i) s += double(x[i]) * x[i];
        out[p] = s;
    }
    return out;
}

void VulkanSelect::set_ensemble(const Ensemble& e) {
    e_ = e;
    const auto g = gram_matrices(e);
    std::vector<float> flat;
    for (int j = 0; j < 4; ++j)
        for (double v : g[j]) flat.push_back(float(v));
    gram_ = Buffer(ctx_, flat.size() * 4);
    gram_.upload(flat.data(), flat.size() * 4);
}

void VulkanSelect::record(Context::Recorder& rec, const Buffer& S, uint32_t P, const std::vector<double>& norm2,
                          const EncodeParams& prm, uint32_t k0, uint32_t kg) {
    const uint64_t N = e_.shape.size(), C = e_.core_size();
    const uint32_t K = kg ? kg : e_.K, T = P * K, tau = prm.tau;
    ensure(state_, uint64_t(T) * sizeof(gpu::SelectState));
    ensure(hist_, uint64_t(T) * BTFZ_HIST_BINS * 4);
    ensure(cand_, uint64_t(T) * tau * 8);
    ensure(sorted_, uint64_t(T) * tau * 8);
    ensure(delta_, uint64_t(T) * tau * 4);
    ensure(norm_, uint64_t(P) * 8);
    ensure(result_, uint64_t(T) * sizeof(gpu::DecideResult));
    ensure(member_, uint64_t(P) * 4);
    std::vector<float> nf(2 * P);
    for (uint32_t p = 0; p < P; ++p) {
        nf[2 * p] = float(norm2[p]);
        nf[2 * p + 1] = float(norm2[p] - double(nf[2 * p]));
    }
    norm_.upload(nf.data(), nf.size() * 4);

    gpu::SelectParams sp{};
    sp.N = uint32_t(C);
    sp.segments = T;
    sp.tau = tau;
    const Pipeline& hist = ctx_.pipeline("select_hist", 3, sizeof(sp));
    const Pipeline& scan = ctx_.pipeline("select_scan", 2, sizeof(sp));
    const Pipeline& compact = ctx_.pipeline("select_compact", 3, sizeof(sp));
    const Pipeline& rank = ctx_.pipeline("select_rank", 2, sizeof(sp));
    const uint64_t sbytes = uint64_t(T) * C * 4;
    const uint32_t groups = div_up(C, 64 * BTFZ_HIST_ITEMS);
    rec.fill_zero(state_, 0, uint64_t(T) * sizeof(gpu::SelectState));
    for (uint32_t pass = 0; pass < 5; ++pass) {
        sp.pass = pass;
        rec.fill_zero(hist_, 0, uint64_t(T) * BTFZ_HIST_BINS * 4);
        rec.dispatch(hist, {{&S, 0, sbytes}, {&state_}, {&hist_}}, &sp, groups, T);
        rec.barrier();
        rec.dispatch(scan, {{&state_}, {&hist_}}, &sp, div_up(T, 64));
        rec.barrier();
    }
    rec.dispatch(compact, {{&S, 0, sbytes}, {&state_}, {&cand_}}, &sp, groups, T);
    rec.barrier();
    rec.dispatch(rank, {{&cand_}, {&sorted_}}, &sp, div_up(tau, 64), T);
    rec.barrier();

    gpu::DecideParams dp{};
    dp.segments = T;
    dp.tau = tau;
    dp.K = K;
    dp.early_stop = prm.early_stop ? 1u : 0u;
    const double thr = double(prm.epsilon) * double(N);
    dp.threshold_hi = float(thr);
    dp.threshold_lo = float(thr - double(dp.threshold_hi));
    dp.gram = prm.error_model == ErrorModel::Gram ? 1u : 0u;
    // Atoms per mode in the ModeDims view, the Gram matrices' sizes: the joint kind's (m1, m2, r, 1)
    // makes select_delta's four-factor product G1 G2 (J^T J) 1.
    const ModeDims d = mode_dims(e_);
    dp.m1 = d.atoms[0];
    dp.m2 = d.atoms[1];
    dp.nL = d.atoms[2];
    dp.nV = d.atoms[3];
    dp.k_offset = k0;
    dp.k_total = e_.K;
    const Pipeline& delta = ctx_.pipeline("select_delta", 3, sizeof(dp));
    const Pipeline& decide = ctx_.pipeline("select_decide", 3, sizeof(dp));
    const Pipeline& member = ctx_.pipeline("membership", 2, sizeof(dp));
    rec.dispatch(delta, {{&sorted_}, {&gram_}, {&delta_}}, &dp, div_up(tau, 64), T);
    rec.barrier();
    rec.dispatch(decide, {{&delta_}, {&norm_}, {&result_}}, &dp, div_up(T, 64));
    rec.barrier();
    rec.dispatch(member, {{&result_}, {&member_}}, &dp, div_up(P, 64));
}

void VulkanSelect::collect_group(const EncodeParams& prm, uint32_t k0, uint32_t kg, PointCode& pc,
                                 std::vector<uint8_t>& reached) {
    const uint64_t N = e_.shape.size();
    const uint32_t tau = prm.tau;
    std::vector<gpu::DecideResult> res(kg);
    std::vector<uint32_t> sorted(uint64_t(kg) * tau * 2);
    result_.download(res.data(), res.size() * sizeof(gpu::DecideResult));
    sorted_.download(sorted.data(), sorted.size() * 4);
    pc.dict_count.resize(e_.K);
    pc.dict_error.resize(e_.K);
    pc.all_locations.resize(e_.K);
    pc.all_values.resize(e_.K);
    reached.resize(e_.K);
    for (uint32_t g = 0; g < kg; ++g) {
        const uint32_t k = k0 + g;
        pc.dict_count[k] = res[g].count;
        pc.dict_error[k] = (double(res[g].err_hi) + double(res[g].err_lo)) / double(N);
        reached[k] = res[g].reached != 0;
        auto& loc = pc.all_locations[k];
        auto& val = pc.all_values[k];
        loc.resize(res[g].count);
        val.resize(res[g].count);
        const uint32_t* s = sorted.data() + uint64_t(g) * tau * 2;
        for (uint32_t z = 0; z < res[g].count; ++z) {
            loc[z] = s[2 * z];
            std::memcpy(&val[z], &s[2 * z + 1], 4);
        }
    }
}

void VulkanSelect::collect(uint32_t P, const EncodeParams& prm, PointCode* out) {
    const uint64_t N = e_.shape.size();
    const uint32_t K = e_.K, T = P * K, tau = prm.tau;
    std::vector<gpu::DecideResult> res(T);
    std::vector<uint32_t> mem(P);
    std::vector<uint32_t> sorted(uint64_t(T) * tau * 2);
    result_.download(res.data(), res.size() * sizeof(gpu::DecideResult));
    member_.download(mem.data(), mem.size() * 4);
    sorted_.download(sorted.data(), sorted.size() * 4);
    for (uint32_t p = 0; p < P; ++p) {
        PointCode& pc = out[p];
        pc = PointCode{};
        pc.membership = uint8_t(mem[p]);
        pc.dict_count.resize(K);
        pc.dict_error.resize(K);
        for (uint32_t k = 0; k < K; ++k) {
            const auto& r = res[p * K + k];
            pc.dict_count[k] = r.count;
            pc.dict_error[k] = (double(r.err_hi) + double(r.err_lo)) / double(N);
        }
        const uint32_t a = pc.membership;
        pc.reached = res[p * K + a].reached != 0;
        pc.error = pc.dict_error[a];
        for (uint32_t k = 0; k < K; ++k) {
            if (!prm.keep_all && k != a) continue;
            std::vector<uint32_t> loc(pc.dict_count[k]);
            std::vector<float> val(pc.dict_count[k]);
            const uint32_t* s = sorted.data() + (uint64_t(p) * K + k) * tau * 2;
            for (uint32_t z = 0; z < pc.dict_count[k]; ++z) {
                loc[z] = s[2 * z];
                std::memcpy(&val[z], &s[2 * z + 1], 4);
            }
            if (k == a) {
                pc.locations = loc;
                pc.values = val;
            }
            if (prm.keep_all) {
                pc.all_locations.push_back(std::move(loc));
                pc.all_values.push_back(std::move(val));
            }
        }
    }
}

}  // namespace btfz::engine
