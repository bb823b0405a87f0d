// Vulkan implementation of the engine kernels (projection, reconstruction, Algorithm 2).
// Work is cut into chunks of (data point, dictionary) pairs whose buffers fit the device's
// maxStorageBufferRange (128 MiB on lavapipe), so any batch size and any data size run.
// Both dictionary kinds (spec 6.3, 6.9) run as mode products in the ModeDims view (kernels.hpp):
// separable, four square modes in order 1, 2, 3, 4; joint angular, the rectangular (nL nV) x r mode
// and the two patch modes (mode 4 is the trivial identity and is skipped), in the cheap order:
// projection shrinks the tensor first (mode 3, N -> C = m1 m2 r, then modes 1, 2 on C elements),
// reconstruction expands it last (modes 1, 2 on C elements, then mode 3, C -> N).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz_shared.h"
#include "mode_product.hpp"
#include "vulkan_select.hpp"

namespace btfz::engine {

namespace {

uint32_t div_up(uint64_t a, uint64_t b) { return uint32_t((a + b - 1) / b); }

class VulkanKernels final : public Kernels {
public:
    explicit VulkanKernels(Context& ctx) : ctx_(ctx), select_(ctx) {}
    std::string name() const override { return "vulkan:" + ctx_.info().name; }

    void set_ensemble(const Ensemble& e) override {
        check_ensemble(e);
        e_ = e;
        d_ = mode_dims(e);
        const uint64_t device_range = ctx_.info().max_storage_buffer_range;
        for (int j = 0; j < 4; ++j) {
            mats_[j][0] = Mats();
            mats_[j][1] = Mats();
            if (j >= e.mode_count()) continue;  // the joint kind's mode 4: identity, no product
            // U is rows x atoms: projection maps rows -> atoms with M(j=r, i=c) = U[r, c],
            // reconstruction atoms -> rows with M(j=c, i=r) = U[r, c]; each row-padded to 4 outputs.
            const uint32_t rows = e.rows(j), atoms = e.atoms(j);
            const uint32_t a4 = (atoms + 3) / 4 * 4, r4 = (rows + 3) / 4 * 4;
            std::vector<float> proj(uint64_t(e.K) * rows * a4, 0.f), rec(uint64_t(e.K) * atoms * r4, 0.f);
            for (uint32_t k = 0; k < e.K; ++k)
                for (uint32_t c = 0; c < atoms; ++c)
                    for (uint32_t r = 0; r < rows; ++r) {
                        const float u = e.at(j, k, r, c);  // U[r, c]
                        proj[(uint64_t(k) * rows + r) * a4 + c] = u;
                        rec[(uint64_t(k) * atoms + c) * r4 + r] = u;
                    }
            for (int inv = 0; inv < 2; ++inv) {
                const std::vector<float>& m = inv ? rec : proj;
                const uint64_t per_k = m.size() / e.K * 4;
                if (per_k > device_range)
                    throw std::invalid_argument(
                        "the Vulkan kernels: one dictionary's mode " + std::to_string(j + 1) + " matrix (" +
                        std::to_string(rows) + " x " + std::to_string(atoms) + ", " + std::to_string(per_k) +
                        " bytes padded) exceeds the device's maxStorageBufferRange of " +
                        std::to_string(device_range) + " bytes: use the native CPU backend (--device native)");
                Mats& out = mats_[j][inv];
                if (uint64_t(e.K) * per_k <= binding_bytes()) {
                    out.all = Buffer(ctx_, m.size() * 4);
                    out.all.upload(m.data(), m.size() * 4);
                } else {
                    // The K matrices exceed one binding (a large joint basis): one buffer per dictionary.
                    out.per_k.resize(e.K);
                    for (uint32_t k = 0; k < e.K; ++k) {
                        out.per_k[k] = Buffer(ctx_, per_k);
                        out.per_k[k].upload(m.data() + uint64_t(k) * (per_k / 4), per_k);
                    }
                }
            }
        }
        select_.set_ensemble(e);
    }

    void project(const float* X, uint32_t count, float* S) override {
        transform(X, count, nullptr, S, false);
    }

    void reconstruct(const float* S, const uint8_t* dict, uint32_t count, float* X) override {
        for (uint32_t p = 0; p < count; ++p)
            if (dict[p] >= e_.K)
                throw std::invalid_argument("reconstruct: dictionary " + std::to_string(dict[p]) + " >= K");
        transform(S, count, dict, X, true);
    }

    void encode(const float* X, uint32_t count, const EncodeParams& prm, PointCode* out) override {
        check_encode_params(e_, prm);
        const uint64_t N = e_.shape.size();
        check_finite(X, N, count);
        const uint32_t per = pairs_per_chunk();
        if (per < e_.K) {
            // One point's K projections exceed a binding: dictionary groups, membership on the host.
            for (uint32_t p = 0; p < count; ++p) encode_grouped(X + uint64_t(p) * N, per, prm, out[p]);
            return;
        }
        const uint32_t points_per_chunk = std::max<uint32_t>(1, per / e_.K);
        for (uint32_t p0 = 0; p0 < count; p0 += points_per_chunk) {
            const uint32_t pc = std::min(points_per_chunk, count - p0);
            encode_chunk(X + uint64_t(p0) * N, pc, prm, out + p0);
        }
    }

private:
    // Bytes one binding may hold (tests: as if only max_pairs_ of the largest tensors fit).
    uint64_t binding_bytes() const {
        if (max_pairs_) return uint64_t(max_pairs_) * std::max(d_.data_size(), d_.core_size()) * 4;
        return std::min<uint64_t>(ctx_.info().max_storage_buffer_range, 1ull << 31);
    }

    // Pairs (point, dictionary) whose tensors (N data or C core floats, the larger: every buffer of a
    // chunk holds at most that many per pair) fit one binding, and a memory budget.
    uint32_t pairs_per_chunk() const {
        const uint64_t bytes = std::max(d_.data_size(), d_.core_size()) * 4;
        if (max_pairs_) return max_pairs_;
        const uint64_t range = std::min<uint64_t>(ctx_.info().max_storage_buffer_range, 1ull << 31);
        const uint64_t budget = std::min<uint64_t>(range, std::max<uint64_t>(ctx_.info().heap_bytes / 8, bytes));
        return uint32_t(std::max<uint64_t>(1, budget / bytes));
    }

    void ensure(Buffer& b, uint64_t bytes) {
        if (b.size() < bytes) b = Buffer(ctx_, bytes);
    }

    // Modes in the order their products run (see the top of this file).
    std::vector<int> mode_order(bool inverse) const {
        if (!e_.joint()) return {0, 1, 2, 3};
        return inverse ? std::vector<int>{0, 1, 2} : std::vector<int>{2, 0, 1};
    }

    // Records the mode products for tensors t = 0..T-1 reading input tensor in_index[t] and matrices
    // of dictionary mat_index[t] (map = pairs in_index, mat_index); returns the buffer holding the
    // result (ping or pong): T tensors of C floats (projection) or N floats (reconstruction).
    const Buffer& record_transform(Context::Recorder& rec, const Buffer& input, uint32_t T,
                                   const std::vector<uint32_t>& map, bool inverse) {
        const uint64_t big = std::max(d_.data_size(), d_.core_size());
        ensure(map_, map.size() * 4);
        map_.upload(map.data(), map.size() * 4);
        // Later modes read tensor t from the previous output: identity map with the same matrices.
        std::vector<uint32_t> map2(map.size());
        for (uint32_t t = 0; t < T; ++t) {
            map2[2 * t] = t;
            map2[2 * t + 1] = map[2 * t + 1];
        }
        ensure(map2_, map2.size() * 4);
        map2_.upload(map2.data(), map2.size() * 4);
        ensure(ping_, T * big * 4);
        ensure(pong_, T * big * 4);
        uint32_t cur[4];
        for (int j = 0; j < 4; ++j) cur[j] = inverse ? d_.atoms[j] : d_.rows[j];
        const Buffer* src = &input;
        Buffer* dst = &ping_;
        bool first = true;
        for (int j : mode_order(inverse)) {
            const uint32_t n_out = inverse ? d_.rows[j] : d_.atoms[j];
            const Mats& m = mats_[j][inverse ? 1 : 0];
            const uint32_t src_tensors = first ? input_tensors(map) : T;
            if (m.per_k.empty()) {
                record_mode_product(ctx_, rec, cur, j, n_out, *src, src_tensors, *dst, m.all, first ? map_ : map2_, T);
            } else {
                // One dispatch per dictionary present; each writes only its own tensors.
                std::vector<uint8_t> used(e_.K, 0);
                for (uint32_t t = 0; t < T; ++t) used[map[2 * t + 1]] = 1;
                for (uint32_t k = 0; k < e_.K; ++k)
                    if (used[k])
                        record_mode_product(ctx_, rec, cur, j, n_out, *src, src_tensors, *dst, m.per_k[k],
                                            first ? map_ : map2_, T, true, k);
            }
            rec.barrier();
            cur[j] = n_out;
            first = false;
            src = dst;
            dst = (dst == &ping_) ? &pong_ : &ping_;
        }
        return *src;
    }

    static uint32_t input_tensors(const std::vector<uint32_t>& map) {
        uint32_t m = 0;
        for (size_t t = 0; t < map.size(); t += 2) m = std::max(m, map[t] + 1);
        return m;
    }

    // project (dict == nullptr: every point with every dictionary) or reconstruct (dict[p]).
    void transform(const float* in, uint32_t count, const uint8_t* dict, float* out, bool inverse) {
        const uint64_t n_in = inverse ? d_.core_size() : d_.data_size();
        const uint64_t n_out = inverse ? d_.data_size() : d_.core_size();
        const uint32_t K = dict ? 1 : e_.K;
        const uint32_t per = pairs_per_chunk();
        const uint64_t total = uint64_t(count) * K;
        for (uint64_t t0 = 0; t0 < total; t0 += per) {
            const uint32_t T = uint32_t(std::min<uint64_t>(per, total - t0));
            const uint32_t p_first = uint32_t(t0 / K), p_last = uint32_t((t0 + T - 1) / K);
            const uint32_t P = p_last - p_first + 1;
            ensure(input_, uint64_t(P) * n_in * 4);
            input_.upload(in + uint64_t(p_first) * n_in, uint64_t(P) * n_in * 4);
            std::vector<uint32_t> map(2 * T);
            for (uint32_t t = 0; t < T; ++t) {
                const uint64_t g = t0 + t;
                const uint32_t p = uint32_t(g / K);
                map[2 * t] = p - p_first;
                map[2 * t + 1] = dict ? dict[p] : uint32_t(g % K);
            }
            Context::Recorder rec(ctx_);
            const Buffer& res = record_transform(rec, input_, T, map, inverse);
            rec.submit_and_wait();
            res.download(out + t0 * n_out, uint64_t(T) * n_out * 4);
        }
    }

    void encode_chunk(const float* X, uint32_t P, const EncodeParams& prm, PointCode* out) {
        const uint64_t N = e_.shape.size();
        const uint32_t K = e_.K, T = P * K;
        ensure(input_, uint64_t(P) * N * 4);
        input_.upload(X, uint64_t(P) * N * 4);
        const std::vector<double> norm2 = squared_norms(X, N, P);
        std::vector<uint32_t> map(2 * T);
        for (uint32_t t = 0; t < T; ++t) {
            map[2 * t] = t / K;
            map[2 * t + 1] = t % K;
        }
        Context::Recorder rec(ctx_);
        const Buffer& S = record_transform(rec, input_, T, map, false);
        select_.record(rec, S, P, norm2, prm);
        rec.submit_and_wait();
        select_.collect(P, prm, out);
    }

    void encode_grouped(const float* X, uint32_t group, const EncodeParams& prm, PointCode& pc) {
        const uint64_t N = e_.shape.size();
        ensure(input_, N * 4);
        input_.upload(X, N * 4);
        const std::vector<double> norm2 = squared_norms(X, N, 1);
        pc = PointCode{};
        std::vector<uint8_t> reached;
        for (uint32_t k0 = 0; k0 < e_.K; k0 += group) {
            const uint32_t kg = std::min(group, e_.K - k0);
            std::vector<uint32_t> map(2 * kg);
            for (uint32_t g = 0; g < kg; ++g) {
                map[2 * g] = 0;
                map[2 * g + 1] = k0 + g;
            }
            Context::Recorder rec(ctx_);
            const Buffer& S = record_transform(rec, input_, kg, map, false);
            select_.record(rec, S, 1, norm2, prm, k0, kg);
            rec.submit_and_wait();
            select_.collect_group(prm, k0, kg, pc, reached);
        }
        const uint32_t a = choose_membership(pc.dict_count, pc.dict_error, reached);
        pc.membership = uint8_t(a);
        pc.reached = reached[a] != 0;
        pc.error = pc.dict_error[a];
        pc.locations = pc.all_locations[a];
        pc.values = pc.all_values[a];
        if (!prm.keep_all) {
            pc.all_locations.clear();
            pc.all_values.clear();
        }
    }

    Context& ctx_;
    VulkanSelect select_;
    Ensemble e_;
    ModeDims d_;
    // Row-padded matrices per mode, [0] projection, [1] reconstruction: all K in one buffer, or one
    // buffer per dictionary where the K together exceed a binding.
    struct Mats {
        Buffer all;
        std::vector<Buffer> per_k;
    };
    Mats mats_[4][2];
    Buffer input_, ping_, pong_, map_, map2_;

public:
    // Tests: pretend only `n` tensors fit one binding, to exercise the grouped paths.
    void limit_pairs(uint32_t n) { max_pairs_ = n; }

private:
    uint32_t max_pairs_ = 0;
};

}  // namespace

void record_mode_product(Context& ctx, Context::Recorder& rec, const uint32_t dims[4], int j, uint32_t n_out,
                         const Buffer& src, uint32_t src_tensors, const Buffer& dst, const Buffer& mats,
                         const Buffer& map, uint32_t T, bool one_mat, uint32_t mat_first) {
    uint64_t A = 1, B = 1;
    for (int m = 0; m < j; ++m) A *= dims[m];
    for (int m = j + 1; m < 4; ++m) B *= dims[m];
    const uint32_t n = dims[j];
    const uint64_t in_size = A * n * B, out_size = A * n_out * B;
    gpu::ModeProductParams p{};
    p.A = uint32_t(A);
    p.n = n;
    p.B = uint32_t(B);
    p.m = n_out;
    p.n4 = (n_out + 3) / 4 * 4;
    p.in_stride = uint32_t(in_size);
    p.out_stride = uint32_t(out_size);
    p.count = T;
    p.one_mat = one_mat ? 1u : 0u;
    p.mat_first = mat_first;
    // A % 4 == 0 makes both strides multiples of 4 too (A divides them): the vec4 addressing holds.
    p.vec4_path = (A % 4 == 0) ? 1u : 0u;
    const Pipeline& pl = p.vec4_path ? ctx.pipeline("mode_product_vec4", 4, sizeof(gpu::ModeProductParams))
                                     : ctx.pipeline("mode_product", 4, sizeof(gpu::ModeProductParams));
    const uint64_t cols = A * B;
    rec.dispatch(pl,
                 {{&src, 0, uint64_t(src_tensors) * in_size * 4},
                  {&dst, 0, uint64_t(T) * out_size * 4},
                  {&mats},
                  {&map, 0, uint64_t(T) * 8}},
                 &p, div_up(div_up(cols, 4), 64), div_up(n_out, 4), T);
}

void record_mode_product(Context& ctx, Context::Recorder& rec, const Shape& s, int j, const Buffer& src,
                         uint32_t src_tensors, const Buffer& dst, const Buffer& mats, const Buffer& map, uint32_t T) {
    const uint32_t dims[4] = {s.dim(0), s.dim(1), s.dim(2), s.dim(3)};
    record_mode_product(ctx, rec, dims, j, s.dim(j), src, src_tensors, dst, mats, map, T);
}

std::unique_ptr<Kernels> make_vulkan_kernels(Context& ctx, uint32_t max_tensors_per_binding) {
    auto k = std::make_unique<VulkanKernels>(ctx);
    k->limit_pairs(max_tensors_per_binding);
    return k;
}

}  // namespace btfz::engine
