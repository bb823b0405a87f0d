// Vulkan backend of Algorithm 1's per-batch work (lines 9-16).
//
// Fused path (used whenever one point's K tensors fit a storage binding, i.e. K <= 14 at the
// UBO2014 shape on lavapipe's 128 MiB): per point and dictionary the mode products give
//   B34 = X x3 U3^T x4 U4^T,  S = B34 x1 U1^T x2 U2^T (line 9),  A12 = X x1 U1^T x2 U2^T,
// so the projection and the partial projections line 16 needs share the expensive nL/nV products
// (cost 2 N (sum_n + m1 + m2) instead of 4 N sum_n for projection plus partial projections).
// The engine's device selection (VulkanSelect, Algorithm 2 without early stop) keeps the tau
// largest |s| and gives the errors (lines 10-11). Line 15 (memberships) is K exponentials per point
// on the host (train_common.cpp): negligible beside the N-sized work, and the host has the errors.
// Then train_z.comp contracts one more mode for just the tau fibres each P_j needs
// (tau * sum_j n_j outputs per pair, for pairs with M above the weight floor); the host adds those
// few values into Z in double.
// Split path (K too large for one binding): Kernels::encode for lines 9-11, then A12/B34 per chunk.
// Both dictionary kinds in the ModeDims view (kernels.hpp, spec 6.9): for the joint angular kind
// (rows m1, m2, nL nV, 1; atoms m1, m2, r, 1) B34 is B3 = X x3 J^T (C = m1 m2 r floats), mode 4 is
// the identity (no product, no Z), and P_3 = A12: its fibre is the A12 row of nL nV floats, so
// modes 1 and 2 take train_z.comp fibres and mode 3 is reduced on the device per (k, l3, row) by
// train_z3.comp over host-built gather lists (no atomics; one float partial sum per batch, added
// into Z in double), K r nL nV floats back a batch instead of tau nL nV a pair.
#include <algorithm>
#include <cmath>

#include "btfz/engine/context.hpp"
#include "btfz/engine/train.hpp"
#include "train_common.hpp"
#include "train_shared.h"
#include "mode_product.hpp"
#include "vulkan_select.hpp"

namespace btfz::engine {

namespace {

uint32_t div_up(uint64_t a, uint64_t b) { return uint32_t((a + b - 1) / b); }

struct ZPair {
    uint32_t tensor, k, point;
};

class VulkanTrainBackend final : public TrainBackend {
public:
    VulkanTrainBackend(Context& ctx, bool force_split, bool force_per_dictionary)
        : ctx_(ctx),
          kernels_(make_vulkan_kernels(ctx)),
          select_(ctx),
          force_split_(force_split),
          force_per_k_(force_per_dictionary) {}
    std::string name() const override { return "vulkan:" + ctx_.info().name; }

    void set_ensemble(const Ensemble& e) override {
        kernels_->set_ensemble(e);  // checks the ensemble (either kind)
        e_ = e;
        d_ = mode_dims(e);
        select_.set_ensemble(e);
        // Matrices for mode_product (projection, rows -> atoms): row-padded M(j=r, i=c) = U[r, c].
        // The joint kind's mode 4 is the 1 x 1 identity: no product, and U4 = 1 in the dictionary
        // buffer so that train_z.comp's P_3 contraction over mode 4 is the A12 row itself. Where a
        // mode's K matrices together exceed one binding (a large joint basis J: K = 8, r = 256 at
        // UBO2014's 22801 pairs is 187 MB), each dictionary gets its own buffer and the product one
        // dispatch per dictionary (mode_product.comp's one_mat), as in the encoder's kernels.
        const uint64_t range = binding_bytes();
        std::vector<float> flat;
        for (int j = 0; j < 4; ++j) {
            const uint32_t rows = d_.rows[j], atoms = d_.atoms[j], a4 = (atoms + 3) / 4 * 4;
            u_off_[j] = uint32_t(flat.size());
            mats_[j] = Mats();
            if (j >= e.mode_count()) {
                flat.insert(flat.end(), e.K, 1.f);
                continue;
            }
            const uint64_t per_k = uint64_t(rows) * a4;  // floats
            if (per_k * 4 > range)
                throw std::invalid_argument(
                    "Vulkan training: one dictionary's mode " + std::to_string(j + 1) + " matrix (" +
                    std::to_string(rows) + " x " + std::to_string(atoms) + ", " + std::to_string(per_k * 4) +
                    " bytes padded) exceeds the device's maxStorageBufferRange of " + std::to_string(range) +
                    " bytes: use the native CPU backend (--device native)");
            std::vector<float> proj(uint64_t(e.K) * per_k, 0.f);
            for (uint32_t k = 0; k < e.K; ++k) {
                const float* U = mode_matrix(e, j, k);  // rows x atoms, column-major
                for (uint32_t r = 0; r < rows; ++r)
                    for (uint32_t c = 0; c < atoms; ++c) proj[(uint64_t(k) * rows + r) * a4 + c] = U[r + uint64_t(rows) * c];
            }
            const bool split_k = force_per_k_ ? e.K > 1 : uint64_t(e.K) * per_k * 4 > range;
            if (!split_k) {
                mats_[j].all = Buffer(ctx_, proj.size() * 4);
                mats_[j].all.upload(proj.data(), proj.size() * 4);
            } else {
                mats_[j].per_k.resize(e.K);
                for (uint32_t k = 0; k < e.K; ++k) {
                    mats_[j].per_k[k] = Buffer(ctx_, per_k * 4);
                    mats_[j].per_k[k].upload(proj.data() + k * per_k, per_k * 4);
                }
            }
            // train_z.comp reads U1, U2 (and U3, U4 for the separable kind), never the joint J.
            if (!e.joint() || j < 2) flat.insert(flat.end(), e.mode[j].begin(), e.mode[j].end());
        }
        dict_ = Buffer(ctx_, flat.size() * 4);
        dict_.upload(flat.data(), flat.size() * 4);
    }

    void accumulate(const float* X, uint32_t count, const TrainParams& prm, double beta,
                    TrainAccum& acc) override {
        const uint32_t per = tensors_per_binding();
        if (per >= e_.K && !force_split_) {
            const uint32_t P = std::max<uint32_t>(1, per / e_.K);
            for (uint32_t p0 = 0; p0 < count; p0 += P)
                fused(X + uint64_t(p0) * e_.shape.size(), std::min(P, count - p0), prm, beta, acc);
        } else {
            split(X, count, prm, beta, acc);
        }
    }

private:
    uint64_t binding_bytes() const { return std::min<uint64_t>(ctx_.info().max_storage_buffer_range, 1ull << 31); }

    uint32_t tensors_per_binding() const {
        const uint64_t N = e_.shape.size();
        const uint64_t range = binding_bytes();
        const uint64_t budget = std::min<uint64_t>(range, std::max<uint64_t>(ctx_.info().heap_bytes / 16, N * 4));
        return uint32_t(std::max<uint64_t>(1, budget / (N * 4)));
    }

    void ensure(Buffer& b, uint64_t bytes) {
        if (b.size() < bytes) b = Buffer(ctx_, std::max<uint64_t>(bytes, 16));
    }

    void upload_u32(Buffer& b, const std::vector<uint32_t>& v) {
        ensure(b, v.size() * 4);
        b.upload(v.data(), v.size() * 4);
    }

    // P points x all K dictionaries in one go (tensor t = p * K + k).
    void fused(const float* X, uint32_t P, const TrainParams& prm, double beta, TrainAccum& acc) {
        const uint64_t N = e_.shape.size();
        const uint32_t K = e_.K, T = P * K;
        ensure(input_, uint64_t(P) * N * 4);
        input_.upload(X, uint64_t(P) * N * 4);
        const std::vector<double> norm2 = squared_norms(X, N, P);
        std::vector<uint32_t> map(2 * T), map2(2 * T);
        for (uint32_t t = 0; t < T; ++t) {
            map[2 * t] = t / K;
            map[2 * t + 1] = map2[2 * t + 1] = t % K;
            map2[2 * t] = t;
        }
        upload_u32(map_, map);
        upload_u32(map2_, map2);
        const uint64_t C = d_.core_size();
        for (Buffer* b : {&tmp_, &a12_}) ensure(*b, uint64_t(T) * N * 4);
        for (Buffer* b : {&b34_, &s_}) ensure(*b, uint64_t(T) * C * 4);
        const EncodeParams ep = training_encode_params(prm);
        {
            Context::Recorder rec(ctx_);
            if (e_.joint()) {
                const uint32_t in[4] = {d_.rows[0], d_.rows[1], d_.rows[2], 1};
                const uint32_t core[4] = {d_.atoms[0], d_.atoms[1], d_.atoms[2], 1};
                mode_product(rec, input_, P, map_, b34_, 2, T, in);     // B3 = X x3 J^T (C floats)
                rec.barrier();
                mode_product(rec, b34_, T, map2_, tmp_, 0, T, core);    // B3 x1
                rec.barrier();
                mode_product(rec, tmp_, T, map2_, s_, 1, T, core);      // S (line 9)
                rec.barrier();
            } else {
                mode_product(rec, input_, P, map_, tmp_, 2, T);   // X x3
                rec.barrier();
                mode_product(rec, tmp_, T, map2_, b34_, 3, T);    // B34
                rec.barrier();
                mode_product(rec, b34_, T, map2_, tmp_, 0, T);    // B34 x1
                rec.barrier();
                mode_product(rec, tmp_, T, map2_, s_, 1, T);      // S (line 9)
                rec.barrier();
            }
            mode_product(rec, input_, P, map_, tmp_, 0, T);   // X x1 (tmp_ free again after S)
            rec.barrier();
            mode_product(rec, tmp_, T, map2_, a12_, 1, T);    // A12
            select_.record(rec, s_, P, norm2, ep);            // lines 10-11
            rec.submit_and_wait();
        }
        std::vector<PointCode> codes(P);
        select_.collect(P, ep, codes.data());
        std::vector<double> e, M(uint64_t(P) * K);
        std::vector<ZPair> pairs;
        for (uint32_t p = 0; p < P; ++p) {
            point_errors(codes[p], N, e);
            soft_memberships(e, beta, membership_error_factor(prm, e_.shape), M.data() + uint64_t(p) * K, acc);  // line 15
            for (uint32_t k = 0; k < K; ++k)
                if (M[uint64_t(p) * K + k] >= prm.weight_floor) pairs.push_back({p * K + k, k, p});
        }
        z_fibres(a12_, b34_, T, pairs, codes, M, prm.tau, acc);
    }

    // Lines 9-11 through Kernels::encode, then A12 and B34 per chunk of contributing pairs.
    void split(const float* X, uint32_t count, const TrainParams& prm, double beta, TrainAccum& acc) {
        const uint64_t N = e_.shape.size();
        const uint32_t K = e_.K;
        std::vector<PointCode> codes(count);
        kernels_->encode(X, count, training_encode_params(prm), codes.data());
        std::vector<double> e, M(uint64_t(count) * K);
        std::vector<std::pair<uint32_t, uint32_t>> all;
        for (uint32_t p = 0; p < count; ++p) {
            point_errors(codes[p], N, e);
            soft_memberships(e, beta, membership_error_factor(prm, e_.shape), M.data() + uint64_t(p) * K, acc);
            for (uint32_t k = 0; k < K; ++k)
                if (M[uint64_t(p) * K + k] >= prm.weight_floor) all.push_back({p, k});
        }
        const uint32_t per = tensors_per_binding();
        for (size_t t0 = 0; t0 < all.size(); t0 += per) {
            const uint32_t T = uint32_t(std::min<size_t>(per, all.size() - t0));
            const uint32_t p_first = all[t0].first, P = all[t0 + T - 1].first - p_first + 1;
            ensure(input_, uint64_t(P) * N * 4);
            input_.upload(X + uint64_t(p_first) * N, uint64_t(P) * N * 4);
            std::vector<uint32_t> map(2 * T), map2(2 * T);
            std::vector<ZPair> pairs(T);
            for (uint32_t t = 0; t < T; ++t) {
                const auto [p, k] = all[t0 + t];
                map[2 * t] = p - p_first;
                map[2 * t + 1] = map2[2 * t + 1] = k;
                map2[2 * t] = t;
                pairs[t] = {t, k, p};
            }
            upload_u32(map_, map);
            upload_u32(map2_, map2);
            for (Buffer* b : {&tmp_, &a12_, &b34_, &s_}) ensure(*b, uint64_t(T) * N * 4);
            {
                Context::Recorder rec(ctx_);
                mode_product(rec, input_, P, map_, tmp_, 0, T);
                if (e_.joint()) {
                    const uint32_t in[4] = {d_.rows[0], d_.rows[1], d_.rows[2], 1};
                    mode_product(rec, input_, P, map_, b34_, 2, T, in);  // B3 = X x3 J^T
                    rec.barrier();
                    mode_product(rec, tmp_, T, map2_, a12_, 1, T);
                } else {
                    mode_product(rec, input_, P, map_, s_, 2, T);
                    rec.barrier();
                    mode_product(rec, tmp_, T, map2_, a12_, 1, T);
                    mode_product(rec, s_, T, map2_, b34_, 3, T);
                }
                rec.submit_and_wait();
            }
            z_fibres(a12_, b34_, T, pairs, codes, M, prm.tau, acc);
        }
    }

    // Line 16 for the given pairs: train_z.comp fibres, summed into Z on the host in pair order.
    // The pairs go in chunks whose fibres (tau * sum_n floats a pair: tau (m1 + m2 + nL nV) for the
    // joint kind, 51 MB a pair at 151 x 151 pairs and tau = 560) fit one binding and the memory
    // budget; the host adds them in pair order either way (force_split, for tests: 3 pairs a chunk).
    void z_fibres(const Buffer& a12, const Buffer& b34, uint32_t tensors, const std::vector<ZPair>& pairs,
                  const std::vector<PointCode>& codes, const std::vector<double>& M, uint32_t tau,
                  TrainAccum& acc) {
        if (pairs.empty()) return;
        if (e_.joint()) z3_device(a12, tensors, pairs, codes, M, tau, acc);
        uint64_t sum_n = 0;
        for (int j = 0; j < fibre_modes(); ++j) sum_n += d_.rows[j];
        const uint64_t per_pair = uint64_t(tau) * sum_n * 4;
        const uint64_t range = binding_bytes();
        if (per_pair > range)
            throw std::invalid_argument("Vulkan training: one pair's Z fibres (tau " + std::to_string(tau) + " x " +
                                        std::to_string(sum_n) + " floats) exceed the device's maxStorageBufferRange of " +
                                        std::to_string(range) + " bytes: use the native CPU backend (--device native)");
        const uint64_t budget = std::min<uint64_t>(range, std::max<uint64_t>(ctx_.info().heap_bytes / 16, per_pair));
        const size_t chunk = force_split_ ? 3 : size_t(std::max<uint64_t>(1, budget / per_pair));
        if (pairs.size() <= chunk) {
            z_chunk(a12, b34, tensors, pairs, codes, M, tau, acc);
            return;
        }
        for (size_t t0 = 0; t0 < pairs.size(); t0 += chunk) {
            const std::vector<ZPair> part(pairs.begin() + t0, pairs.begin() + std::min(pairs.size(), t0 + chunk));
            z_chunk(a12, b34, tensors, part, codes, M, tau, acc);
        }
    }

    void z_chunk(const Buffer& a12, const Buffer& b34, uint32_t tensors, const std::vector<ZPair>& pairs,
                 const std::vector<PointCode>& codes, const std::vector<double>& M, uint32_t tau,
                 TrainAccum& acc) {
        if (pairs.empty()) return;
        const ModeDims& d = d_;
        const uint64_t N = d.data_size(), C = d.core_size();
        const uint32_t K = e_.K, T = uint32_t(pairs.size());
        const int modes = fibre_modes();
        uint32_t sum_n = 0;
        for (int j = 0; j < modes; ++j) sum_n += d.rows[j];
        acc.pairs += T;
        std::vector<uint32_t> pk(2 * T), loc(uint64_t(T) * tau);
        std::vector<float> w(uint64_t(T) * tau);
        for (uint32_t t = 0; t < T; ++t) {
            const ZPair& z = pairs[t];
            pk[2 * t] = z.tensor;
            pk[2 * t + 1] = z.k;
            const double m = M[uint64_t(z.point) * K + z.k];
            for (uint32_t c = 0; c < tau; ++c) {
                loc[uint64_t(t) * tau + c] = codes[z.point].all_locations[z.k][c];
                w[uint64_t(t) * tau + c] = float(m * codes[z.point].all_values[z.k][c]);
            }
        }
        upload_u32(pair_, pk);
        upload_u32(loc_, loc);
        ensure(w_, w.size() * 4);
        w_.upload(w.data(), w.size() * 4);
        const uint64_t fib_count = uint64_t(T) * tau * sum_n;
        ensure(out_, fib_count * 4);
        gpu::TrainZParams zp{};
        zp.m1 = d.rows[0];
        zp.m2 = d.rows[1];
        zp.R3 = d.rows[2];
        zp.R4 = d.rows[3];
        zp.a3 = d.atoms[2];
        zp.tau = tau;
        zp.pairs = T;
        zp.Na = uint32_t(N);
        zp.Nb = uint32_t(C);
        zp.sum_n = sum_n;
        zp.u_off1 = u_off_[1];
        zp.u_off2 = u_off_[2];
        zp.u_off3 = u_off_[3];
        {
            Context::Recorder rec(ctx_);
            const Pipeline& pl = ctx_.pipeline("train_z", 7, sizeof(gpu::TrainZParams));
            rec.dispatch(pl,
                         {{&a12, 0, uint64_t(tensors) * N * 4},
                          {&b34, 0, uint64_t(tensors) * C * 4},
                          {&dict_},
                          {&loc_, 0, loc.size() * 4},
                          {&w_, 0, w.size() * 4},
                          {&pair_, 0, pk.size() * 4},
                          {&out_, 0, fib_count * 4}},
                         &zp, div_up(uint64_t(tau) * sum_n, 64), T);
            rec.submit_and_wait();
        }
        std::vector<float> fib(fib_count);
        out_.download(fib.data(), fib_count * 4);
        for (uint32_t t = 0; t < T; ++t) {
            const uint32_t k = pairs[t].k;
            for (uint32_t c = 0; c < tau; ++c) {
                const uint32_t L = loc[uint64_t(t) * tau + c];
                const uint32_t a1 = d.atoms[0], a2 = d.atoms[1], a3 = d.atoms[2];
                const uint32_t l[4] = {L % a1, (L / a1) % a2, (L / (a1 * a2)) % a3, L / (a1 * a2 * a3)};
                const float* f = fib.data() + (uint64_t(t) * tau + c) * sum_n;
                for (int j = 0; j < modes; ++j) {
                    // Z(j,k) is rows x atoms (column-major): column l_j gets the fibre of P_j.
                    const uint32_t n = d.rows[j];
                    double* Z = acc.Z[j].data() + (uint64_t(k) * d.atoms[j] + l[j]) * n;
                    for (uint32_t r = 0; r < n; ++r) Z[r] += f[r];
                    f += n;
                }
            }
        }
    }

    // Modes whose Z comes from train_z.comp fibres: 1..4 separable, 1..2 joint (mode 3: z3_device).
    int fibre_modes() const { return e_.joint() ? 2 : 4; }

    // The joint kind's mode-3 Z on the device (train_z3.comp): the kept coefficients of the batch
    // grouped by (k, l3) on the host in pair then coefficient order (a stable counting sort), one
    // float partial sum per (k, l3, row) and batch, added into Z in double here. Deterministic; it
    // moves K r nL nV floats a batch instead of tau nL nV a pair.
    void z3_device(const Buffer& a12, uint32_t tensors, const std::vector<ZPair>& pairs,
                   const std::vector<PointCode>& codes, const std::vector<double>& M, uint32_t tau,
                   TrainAccum& acc) {
        const ModeDims& d = d_;
        const uint32_t K = e_.K, a3 = d.atoms[2], R3 = d.rows[2];
        const uint64_t N = d.data_size(), s12 = uint64_t(d.rows[0]) * d.rows[1];
        const uint32_t G = K * a3;
        std::vector<uint32_t> off(G + 1, 0);
        for (const ZPair& z : pairs)
            for (uint32_t c = 0; c < tau; ++c) ++off[z.k * a3 + uint32_t(codes[z.point].all_locations[z.k][c] / s12) + 1];
        for (uint32_t g = 0; g < G; ++g) off[g + 1] += off[g];
        const uint64_t E = off[G];
        std::vector<uint32_t> base(std::max<uint64_t>(E, 1)), fill(off.begin(), off.end() - 1);
        std::vector<float> w(std::max<uint64_t>(E, 1));
        for (const ZPair& z : pairs) {
            const double m = M[uint64_t(z.point) * K + z.k];
            for (uint32_t c = 0; c < tau; ++c) {
                const uint32_t L = codes[z.point].all_locations[z.k][c];
                const uint32_t e = fill[z.k * a3 + uint32_t(L / s12)]++;
                base[e] = uint32_t(uint64_t(z.tensor) * N + L % s12);
                w[e] = float(m * codes[z.point].all_values[z.k][c]);
            }
        }
        upload_u32(z3_off_, off);
        upload_u32(z3_base_, base);
        ensure(z3_w_, w.size() * 4);
        z3_w_.upload(w.data(), w.size() * 4);
        // Groups per dispatch: their output fits one binding and the budget (tests: 5 groups).
        const uint64_t per_group = uint64_t(R3) * 4;
        const uint64_t range = binding_bytes();
        const uint64_t budget = std::min<uint64_t>(range, std::max<uint64_t>(ctx_.info().heap_bytes / 16, per_group));
        const uint32_t chunk = force_split_ ? 5u : uint32_t(std::min<uint64_t>({budget / per_group, 65535, G}));
        std::vector<float> out;
        for (uint32_t g0 = 0; g0 < G; g0 += chunk) {
            const uint32_t n = std::min(chunk, G - g0);
            if (off[g0 + n] == off[g0]) continue;  // no coefficient in these groups
            ensure(z3_out_, uint64_t(n) * per_group);
            gpu::TrainZ3Params zp{};
            zp.R3 = R3;
            zp.s12 = uint32_t(s12);
            zp.group_first = g0;
            zp.groups = n;
            {
                Context::Recorder rec(ctx_);
                const Pipeline& pl = ctx_.pipeline("train_z3", 5, sizeof(gpu::TrainZ3Params));
                rec.dispatch(pl,
                             {{&a12, 0, uint64_t(tensors) * N * 4},
                              {&z3_off_, 0, off.size() * 4},
                              {&z3_base_, 0, base.size() * 4},
                              {&z3_w_, 0, w.size() * 4},
                              {&z3_out_, 0, uint64_t(n) * per_group}},
                             &zp, div_up(R3, 64), n);
                rec.submit_and_wait();
            }
            out.resize(uint64_t(n) * R3);
            z3_out_.download(out.data(), out.size() * 4);
            // Z(3,k) is (nL nV) x r column-major: column l3 of dictionary k starts at (k r + l3) nL nV.
            double* Z = acc.Z[2].data() + uint64_t(g0) * R3;
            for (uint64_t q = 0; q < out.size(); ++q) Z[q] += out[q];
        }
    }

    // dst[t] = src[map[2t]] x_j U(j, map[2t+1])^T for t < T (mode_product.comp); the input tensors
    // have extents dims (default: the data rows), mode j goes from dims[j] to atoms(j) values.
    // Per-dictionary matrices: one dispatch per k, each writing only the tensors of dictionary k.
    void mode_product(Context::Recorder& rec, const Buffer& src, uint32_t src_tensors, const Buffer& map,
                      const Buffer& dst, int j, uint32_t T, const uint32_t* dims = nullptr) {
        const uint32_t* in = dims ? dims : d_.rows;
        if (mats_[j].per_k.empty()) {
            record_mode_product(ctx_, rec, in, j, d_.atoms[j], src, src_tensors, dst, mats_[j].all, map, T);
            return;
        }
        for (uint32_t k = 0; k < e_.K; ++k)
            record_mode_product(ctx_, rec, in, j, d_.atoms[j], src, src_tensors, dst, mats_[j].per_k[k], map, T,
                                true, k);
    }

    struct Mats {
        Buffer all;                 // the K matrices, one after another
        std::vector<Buffer> per_k;  // or one buffer each (they exceed one binding together)
    };

    Context& ctx_;
    std::unique_ptr<Kernels> kernels_;
    VulkanSelect select_;
    bool force_split_, force_per_k_;
    Ensemble e_;
    ModeDims d_;
    Mats mats_[4];
    Buffer dict_;
    uint32_t u_off_[4] = {0, 0, 0, 0};
    Buffer input_, tmp_, a12_, b34_, s_, map_, map2_, pair_, loc_, w_, out_;
    Buffer z3_off_, z3_base_, z3_w_, z3_out_;
};

}  // namespace

std::unique_ptr<TrainBackend> make_vulkan_train_backend(Context& ctx, bool force_split, bool force_per_dictionary) {
    return std::make_unique<VulkanTrainBackend>(ctx, force_split, force_per_dictionary);
}

}  // namespace btfz::engine
