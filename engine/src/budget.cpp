// Budgeted compression: global allocation of the coefficients over patches and channels, fitted to
// a byte budget with the real file size (budget.hpp explains the greedy).
#include "btfz/engine/budget.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "btfz/colour.hpp"
#include "btfz/half.hpp"

namespace btfz::engine {

std::array<double, 3> log_rgb_channel_weights(const Preprocess& pre) {
    if (!pre.yuv) return {1, 1, 1};
    // Squared column norms of yuv_to_rgb (btfz/colour.hpp): the RGB error of a unit channel error.
    const double u_g = 0.39465, u_b = 2.03211, v_r = 1.13983, v_g = 0.58060;
    return {3.0, u_g * u_g + u_b * u_b, v_r * v_r + v_g * v_g};
}

std::vector<double> inside_fraction(const Material& m) {
    std::vector<double> f(m.patch_count());
    const uint32_t px_count = m.patches_x();
    for (uint32_t p = 0; p < f.size(); ++p) {
        const uint32_t px = p % px_count, py = p / px_count;
        const uint32_t wx = std::min(m.m1, m.width - px * m.m1), wy = std::min(m.m2, m.height - py * m.m2);
        f[p] = double(wx) * wy / (double(m.m1) * m.m2);
    }
    return f;
}

std::vector<std::array<double, 3>> linear_rgb_patch_weights(const io::Source& src, const Preprocess& pre,
                                                            uint32_t m1, uint32_t m2) {
    const uint32_t W = src.width(), H = src.height();
    const uint32_t nL = uint32_t(src.lights().size()), nV = uint32_t(src.views().size());
    const uint64_t pairs = uint64_t(nL) * nV, n = uint64_t(m1) * m2;
    if (pre.normalize && pre.stddev.size() != pairs)
        throw std::invalid_argument("linear_rgb_patch_weights: normalisation statistics do not match the source");
    const uint32_t px_count = (W + m1 - 1) / m1, py_count = (H + m2 - 1) / m2;
    std::vector<std::array<double, 3>> w(uint64_t(px_count) * py_count);
    std::vector<float> buf(3 * n * pairs);
    for (uint32_t py = 0; py < py_count; ++py)
        for (uint32_t px = 0; px < px_count; ++px) {
            src.read_rgb(int64_t(px) * m1, int64_t(py) * m2, m1, m2, buf.data());
            const uint32_t wx = std::min(m1, W - px * m1), wy = std::min(m2, H - py * m2);
            std::array<double, 3> a{0, 0, 0};
            for (uint64_t j = 0; j < pairs; ++j) {
                const double s2 = pre.normalize ? double(pre.stddev[j]) * pre.stddev[j] : 1.0;
                for (uint32_t ty = 0; ty < wy; ++ty)
                    for (uint32_t tx = 0; tx < wx; ++tx) {
                        const uint64_t t = uint64_t(ty) * m1 + tx;
                        // a_c += std^2 sum_k (d rgb_k / d c)^2 (btfz/colour.hpp, both colour models).
                        const float rgb[3] = {buf[(0 * pairs + j) * n + t], buf[(1 * pairs + j) * n + t],
                                              buf[(2 * pairs + j) * n + t]};
                        double J[3][3];
                        channel_jacobian(pre, rgb, J);
                        for (int c = 0; c < 3; ++c)
                            a[c] += s2 * (J[0][c] * J[0][c] + J[1][c] * J[1][c] + J[2][c] * J[2][c]);
                    }
            }
            for (int c = 0; c < 3; ++c) a[c] /= double(n * pairs);
            w[uint64_t(py) * px_count + px] = a;
        }
    return w;
}

namespace {

// The pool's channels with the first counts[c][p] coefficients of every patch.
void truncate_into(const Material& pool, const std::vector<std::vector<uint16_t>>& counts, Material& out) {
    for (size_t c = 0; c < pool.channels.size(); ++c) {
        const SparseChannel& in = pool.channels[c];
        SparseChannel& o = out.channels[c];
        o.counts = counts[c];
        o.locations.clear();
        o.values.clear();
        uint64_t at = 0;
        uint16_t most = 0;
        for (size_t p = 0; p < in.counts.size(); ++p) {
            const uint16_t n = counts[c][p];
            o.locations.insert(o.locations.end(), in.locations.begin() + at, in.locations.begin() + at + n);
            o.values.insert(o.values.end(), in.values.begin() + at, in.values.begin() + at + n);
            most = std::max(most, n);
            at += in.counts[p];
        }
        // tau is the most coefficients any patch keeps (spec: counts <= tau).
        o.tau = most;
    }
}

Material skeleton(const Material& pool) {
    Material m;
    m.width = pool.width;
    m.height = pool.height;
    m.m1 = pool.m1;
    m.m2 = pool.m2;
    m.lights = pool.lights;
    m.views = pool.views;
    m.pre = pool.pre;
    m.K = pool.K;
    m.writer = pool.writer;
    m.settings = pool.settings;
    m.extra_chunks = pool.extra_chunks;
    m.channels.resize(pool.channels.size());
    for (size_t c = 0; c < pool.channels.size(); ++c) {
        const SparseChannel& in = pool.channels[c];
        SparseChannel& o = m.channels[c];
        o.name = in.name;
        o.tau = 0;
        o.epsilon = in.epsilon;
        o.error_model = in.error_model;
        o.encoded_with_fp16 = in.encoded_with_fp16;
        o.ensemble = in.ensemble;
        o.membership = in.membership;
    }
    return m;
}

}  // namespace

uint64_t empty_file_bytes(const Material& m, const WriteOptions& w) {
    Material e = skeleton(m);
    for (auto& c : e.channels) {
        c.membership.assign(m.patch_count(), 0);
        c.counts.assign(m.patch_count(), 0);
    }
    return write_material_memory(e, w).size();
}

BudgetFit fit_budget(const Material& pool, const std::vector<uint32_t>& slot, const BudgetParams& prm) {
    const size_t C = pool.channels.size();
    const uint32_t P = pool.patch_count();
    if (slot.size() != C) throw std::invalid_argument("fit_budget: one weight slot per channel expected");
    for (size_t c = 0; c < C; ++c) {
        if (slot[c] > 2) throw std::invalid_argument("fit_budget: channel slot > 2");
        if (!(prm.weight[slot[c]] > 0) || !std::isfinite(prm.weight[slot[c]]))
            throw std::invalid_argument(std::string("budget weight of channel ") + pool.channels[c].name +
                                        " must be finite and > 0");
        if (pool.channels[c].counts.size() != P || pool.channels[c].membership.size() != P)
            throw std::invalid_argument(std::string("fit_budget: channel ") + pool.channels[c].name +
                                        " does not have one count and membership per patch");
    }
    const std::vector<double> inside = inside_fraction(pool);
    const bool per_patch = !prm.patch_weight.empty();
    if (per_patch) {
        if (prm.patch_weight.size() != P)
            throw std::invalid_argument("fit_budget: " + std::to_string(prm.patch_weight.size()) +
                                        " patch weights for " + std::to_string(P) + " patches");
        for (const auto& w : prm.patch_weight)
            for (double v : w)
                if (!(v >= 0) || !std::isfinite(v))
                    throw std::invalid_argument("fit_budget: patch weights must be finite and >= 0");
    }

    // One key per candidate: its weighted error reduction. The value stored is fp16, and with
    // orthonormal dictionaries the reduction of keeping the rounded value h of a coefficient s is
    // 2 h s - h^2 = h^2 + O(rounding), so h^2 ranks as well as s^2 and stays non-increasing in a list.
    if (!(prm.border >= 0) || !std::isfinite(prm.border))
        throw std::invalid_argument("fit_budget: border weight must be finite and >= 0");
    const bool border = prm.border > 0;
    // Per channel, dictionary k and spatial atoms (a1, a2): the interior energies in1, in2.
    std::vector<std::vector<double>> in1(C), in2(C);
    if (border)
        for (size_t c = 0; c < C; ++c) {
            const Ensemble& e = pool.channels[c].ensemble;
            const uint32_t m[2] = {e.shape.m1, e.shape.m2};
            for (int j = 0; j < 2; ++j) {
                std::vector<double>& in = j == 0 ? in1[c] : in2[c];
                in.assign(size_t(e.K) * m[j], 0.0);
                if (e.mode[j].size() != size_t(e.K) * m[j] * m[j])
                    throw std::invalid_argument("fit_budget: border weights need the pool's dictionaries");
                for (uint32_t k = 0; k < e.K; ++k)
                    for (uint32_t a = 0; a < m[j]; ++a)
                        for (uint32_t r = 1; r + 1 < m[j]; ++r) {
                            const double u = e.at(j, k, r, a);
                            in[size_t(k) * m[j] + a] += u * u;
                        }
            }
        }
    auto border_factor = [&](size_t c, uint32_t p, uint32_t loc) {
        const SparseChannel& ch = pool.channels[c];
        const uint32_t m1 = ch.ensemble.shape.m1, m2 = ch.ensemble.shape.m2, k = ch.membership[p];
        const double b = 1 - in1[c][size_t(k) * m1 + loc % m1] * in2[c][size_t(k) * m2 + (loc / m1) % m2];
        return 1 + prm.border * std::max(0.0, b);
    };
    auto key_at = [&](size_t c, uint32_t p, uint64_t i) {
        const SparseChannel& ch = pool.channels[c];
        const double h = half_to_float(ch.values[i]);
        const double w = per_patch ? prm.patch_weight[p][slot[c]] : prm.weight[slot[c]] * inside[p];
        return float(w * h * h * (border ? border_factor(c, p, ch.locations[i]) : 1.0));
    };
    std::vector<std::vector<uint64_t>> start(C);
    std::vector<float> keys;
    uint64_t candidates = 0;
    for (const auto& ch : pool.channels) candidates += ch.values.size();
    keys.reserve(candidates);
    for (size_t c = 0; c < C; ++c) {
        const SparseChannel& ch = pool.channels[c];
        start[c].resize(P + 1);
        uint64_t at = 0;
        for (uint32_t p = 0; p < P; ++p) {
            start[c][p] = at;
            at += ch.counts[p];
        }
        start[c][P] = at;
        if (at != ch.locations.size() || at != ch.values.size())
            throw std::invalid_argument(std::string("fit_budget: channel ") + ch.name +
                                        ": counts do not add up to the coefficients");
        for (uint32_t p = 0; p < P; ++p)
            for (uint64_t i = start[c][p]; i < start[c][p + 1]; ++i) keys.push_back(key_at(c, p, i));
    }
    // With border weights a list's keys are not ordered, so allocate() reads each candidate's own
    // key: kept unsorted (candidate order: channel by channel, each channel's lists in patch order).
    std::vector<float> own_keys;
    std::vector<uint64_t> channel_base(C, 0);
    if (border) {
        own_keys = keys;
        for (size_t c = 1; c < C; ++c) channel_base[c] = channel_base[c - 1] + start[c - 1][P];
    }
    std::sort(keys.begin(), keys.end(), std::greater<float>());
    const uint64_t total = keys.size();

    BudgetFit fit;
    fit.pool_coefficients = total;
    Material m = skeleton(pool);
    std::vector<std::vector<uint16_t>> counts(C, std::vector<uint16_t>(P, 0));
    // Keeps every candidate whose key is >= the T-th largest key (T = 0: none). A list's keys are
    // non-increasing, so that is a prefix of each list.
    auto allocate = [&](uint64_t T) {
        uint64_t kept = 0;
        const float lambda = T == 0 ? 0.f : keys[T - 1];
        if (border) {
            // Every candidate at or above the threshold, in its list's (magnitude) order.
            for (size_t c = 0; c < C; ++c) {
                const SparseChannel& in = pool.channels[c];
                SparseChannel& o = m.channels[c];
                o.locations.clear();
                o.values.clear();
                uint16_t most = 0;
                for (uint32_t p = 0; p < P; ++p) {
                    uint16_t n = 0;
                    if (T > 0)
                        for (uint64_t i = start[c][p]; i < start[c][p + 1]; ++i)
                            if (own_keys[channel_base[c] + i] >= lambda) {
                                o.locations.push_back(in.locations[i]);
                                o.values.push_back(in.values[i]);
                                ++n;
                            }
                    counts[c][p] = n;
                    most = std::max(most, n);
                    kept += n;
                }
                o.counts = counts[c];
                o.tau = most;
            }
            return kept;
        }
        for (size_t c = 0; c < C; ++c) {
            for (uint32_t p = 0; p < P; ++p) {
                uint64_t n = 0;
                if (T > 0) {
                    // First position in the list whose key is below lambda.
                    uint64_t lo = start[c][p], hi = start[c][p + 1];
                    while (lo < hi) {
                        const uint64_t mid = lo + (hi - lo) / 2;
                        if (key_at(c, p, mid) >= lambda) lo = mid + 1;
                        else hi = mid;
                    }
                    n = lo - start[c][p];
                }
                counts[c][p] = uint16_t(n);
                kept += n;
            }
        }
        truncate_into(pool, counts, m);
        return kept;
    };
    auto measure = [&](uint64_t T, std::vector<uint8_t>& bytes) {
        allocate(T);
        bytes = write_material_memory(m, prm.write);
        ++fit.files;
        return uint64_t(bytes.size());
    };

    std::vector<uint8_t> best, trial;
    const uint64_t empty = measure(0, best);
    fit.empty_bytes = empty;
    if (empty > prm.budget_bytes)
        throw std::invalid_argument("a budget of " + std::to_string(prm.budget_bytes) + " bytes is below the " +
                                    std::to_string(empty) +
                                    " bytes of this file with no coefficients at all (dictionaries, metadata, "
                                    "normalisation, per-patch membership and counts)");
    // Search the largest T whose file fits: lo always fits (its bytes are in `best`), hi never does.
    // The size grows about linearly with T (5 bytes a coefficient before zstd), so each step
    // interpolates between the two ends, falling back to halving when that does not shrink the
    // interval fast enough; the real size decides every step, so the result never exceeds the budget.
    uint64_t lo = 0, hi = total + 1, size_lo = empty, size_hi = 0;
    if (total > 0) {
        const uint64_t s = measure(total, trial);
        if (s <= prm.budget_bytes) {
            lo = total;
            size_lo = s;
            best.swap(trial);
            fit.pool_exhausted = true;
        } else {
            hi = total;
            size_hi = s;
        }
    }
    // One step of either search below: T = mid becomes the end that fits (its file kept) or the other.
    auto step = [&](uint64_t mid, auto&& measure_at, uint64_t& fits, uint64_t& fits_size, uint64_t& over,
                    uint64_t& over_size) {
        const uint64_t s = measure_at(mid, trial);
        if (s <= prm.budget_bytes) {
            fits = mid;
            fits_size = s;
            best.swap(trial);
        } else {
            over = mid;
            over_size = s;
        }
    };
    bool halve = false;
    while (hi - lo > 1 && fit.files < prm.max_files) {
        uint64_t mid;
        if (!halve && size_hi > size_lo) {
            const double f = double(prm.budget_bytes - size_lo) / double(size_hi - size_lo);
            mid = lo + uint64_t(f * double(hi - lo));
        } else {
            mid = lo + (hi - lo) / 2;
        }
        mid = std::min(std::max(mid, lo + 1), hi - 1);
        const uint64_t before = hi - lo;
        step(mid, measure, lo, size_lo, hi, size_hi);
        // Interpolation can creep from one side; halve next when the interval did not at least halve.
        halve = !halve && (hi - lo) * 2 > before;
    }
    fit.search_coefficients = lo;
    // The final zstd level: the file at lo, then upward into the bytes it saves. Its size also grows
    // about linearly with T, with the slope of the search's scaled by how much the level saves.
    if (prm.final_zstd_level != 0 && prm.final_zstd_level != prm.write.zstd_level) {
        WriteOptions fw = prm.write;
        fw.zstd_level = prm.final_zstd_level;
        auto measure_final = [&](uint64_t T, std::vector<uint8_t>& bytes) {
            allocate(T);
            bytes = write_material_memory(m, fw);
            ++fit.files;
            ++fit.final_files;
            return uint64_t(bytes.size());
        };
        uint64_t f_lo = measure_final(lo, trial);
        if (f_lo <= prm.budget_bytes) {
            best.swap(trial);
            uint64_t f_hi = 0, h = total + 1;  // h: the least T known not to fit at the final level
            // Illinois weights on the ends' distances from the budget: where the same end moves twice
            // running, the other end's distance is halved, so that the interpolation does not creep
            // towards the budget from one side (a refitted pool, whose whole file is just over the
            // budget, took 5 files to move 0 coefficients without them).
            double w_lo = 1, w_hi = 1;
            int last = 0;  // -1: lo moved last, +1: h did
            while (fit.final_files < prm.max_final_files && h - lo > 1 &&
                   (prm.budget_bytes - f_lo) * 1000 > prm.budget_bytes) {
                // Interpolate between the ends once both are measured; before that, extrapolate with
                // the bytes per coefficient of the file at lo (at lo = 0: the search's slope).
                uint64_t mid;
                if (f_hi > f_lo) {
                    const double g_lo = w_lo * double(prm.budget_bytes - f_lo),
                                 g_hi = w_hi * double(f_hi - prm.budget_bytes);
                    mid = lo + uint64_t(double(h - lo) * g_lo / std::max(g_lo + g_hi, 1e-9));
                } else {
                    const double slope = lo > 0 ? double(f_lo > empty ? f_lo - empty : 1) / double(lo)
                                                : double(size_hi - size_lo) / double(hi - lo);
                    mid = lo + uint64_t(double(prm.budget_bytes - f_lo) / std::max(slope, 1e-9));
                }
                mid = std::min(std::max(mid, lo + 1), h - 1);
                const uint64_t lo_before = lo;
                step(mid, measure_final, lo, f_lo, h, f_hi);
                const int moved = lo != lo_before ? -1 : 1;
                if (moved < 0) w_lo = 1;
                else w_hi = 1;
                if (moved == last) {
                    if (moved > 0) w_lo *= 0.5;
                    else w_hi *= 0.5;
                }
                last = moved;
            }
        }
        // else (not seen: a higher level larger than the search's) the search's file stays.
        if (lo == total) fit.pool_exhausted = true;
    }
    fit.coefficients = allocate(lo);
    fit.threshold = lo == 0 ? 0.0 : keys[lo - 1];
    fit.bytes = std::move(best);
    fit.whole_lists_per_channel.assign(C, 0);
    for (size_t c = 0; c < C; ++c)
        for (uint32_t p = 0; p < P; ++p)
            if (counts[c][p] > 0 && counts[c][p] == pool.channels[c].counts[p] &&
                counts[c][p] == pool.channels[c].tau)
                ++fit.whole_lists_per_channel[c];
    for (uint64_t w : fit.whole_lists_per_channel) fit.whole_lists += w;
    fit.material = std::move(m);
    return fit;
}

std::vector<ChannelQuality> decoded_quality(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                            const Material& decoded, const std::vector<uint32_t>& slot,
                                            const PatchReader& read, uint32_t batch) {
    if (batch == 0) throw std::invalid_argument("batch = 0 patches");
    const size_t C = decoded.channels.size();
    if (slot.size() != C) throw std::invalid_argument("decoded_quality: one slot per channel expected");
    const Shape shape = decoded.shape();
    const uint64_t N = shape.size();
    const uint32_t P = decoded.patch_count(), px_count = decoded.patches_x();
    std::vector<std::unique_ptr<Kernels>> kernels;
    std::vector<std::vector<uint64_t>> start(C);
    for (size_t c = 0; c < C; ++c) {
        if (slot[c] > 2) throw std::invalid_argument("decoded_quality: channel slot > 2");
        kernels.push_back(make_kernels());
        kernels.back()->set_ensemble(decoded.channels[c].ensemble);
        start[c].assign(1, 0);
        for (uint16_t n : decoded.channels[c].counts) start[c].push_back(start[c].back() + n);
    }
    std::array<bool, 3> used{false, false, false};
    for (size_t c = 0; c < C; ++c) used[slot[c]] = true;
    // Dense cores of each channel's ensemble: N values, or m1 m2 r for joint dictionaries (spec 6.9).
    uint64_t core = 0;
    for (const auto& ch : decoded.channels) core = std::max(core, ch.ensemble.core_size());
    std::vector<float> S(uint64_t(batch) * core), R(uint64_t(batch) * N);
    std::vector<double> err(C, 0), energy(C, 0);
    std::vector<uint32_t> reached(C, 0);
    uint64_t elements = 0;
    for_each_patch_batch(read, used, N, P, batch, [&](uint32_t first, uint32_t n, float* const ptrs[3]) {
        for (size_t c = 0; c < C; ++c) {
            const SparseChannel& ch = decoded.channels[c];
            const uint64_t Cc = ch.ensemble.core_size();
            std::fill(S.begin(), S.begin() + uint64_t(n) * Cc, 0.f);
            for (uint32_t i = 0; i < n; ++i)
                for (uint64_t q = start[c][first + i]; q < start[c][first + i + 1]; ++q) {
                    if (ch.locations[q] >= Cc)
                        throw std::invalid_argument(std::string("decoded_quality: channel ") + ch.name + " location " +
                                                    std::to_string(ch.locations[q]) + " >= core size " +
                                                    std::to_string(Cc));
                    S[uint64_t(i) * Cc + ch.locations[q]] = half_to_float(ch.values[q]);
                }
            kernels[c]->reconstruct(S.data(), ch.membership.data() + first, n, R.data());
            for (uint32_t i = 0; i < n; ++i) {
                const uint32_t p = first + i, px = p % px_count, py = p / px_count;
                const uint32_t wx = std::min(shape.m1, decoded.width - px * shape.m1);
                const uint32_t wy = std::min(shape.m2, decoded.height - py * shape.m2);
                const float* x = ptrs[slot[c]] + uint64_t(i) * N;
                const float* r = R.data() + uint64_t(i) * N;
                double e = 0, en = 0;
                for (uint32_t v = 0; v < shape.nV; ++v)
                    for (uint32_t l = 0; l < shape.nL; ++l)
                        for (uint32_t i2 = 0; i2 < wy; ++i2)
                            for (uint32_t i1 = 0; i1 < wx; ++i1) {
                                const uint64_t idx = shape.index(i1, i2, l, v);
                                const double d = double(x[idx]) - double(r[idx]);
                                e += d * d;
                                en += double(x[idx]) * x[idx];
                            }
                const uint64_t count = uint64_t(wx) * wy * shape.nL * shape.nV;
                err[c] += e;
                energy[c] += en;
                reached[c] += e <= double(ch.epsilon) * double(count) ? 1 : 0;
                if (c == 0) elements += count;
            }
        }
    });
    std::vector<ChannelQuality> q(C);
    for (size_t c = 0; c < C; ++c) {
        q[c].mean_error = elements ? err[c] / double(elements) : 0;
        q[c].mean_energy = elements ? energy[c] / double(elements) : 0;
        q[c].reached = reached[c];
    }
    return q;
}

}  // namespace btfz::engine
