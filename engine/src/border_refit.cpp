// Border-aware values (border_refit.hpp explains the least squares).
#include "btfz/engine/border_refit.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "btfz/format.hpp"
#include "btfz/half.hpp"

namespace btfz::engine {

unsigned patch_sides(uint64_t p, uint64_t px_count, uint64_t py_count) {
    const uint64_t px = p % px_count, py = p / px_count;
    unsigned s = 0;
    if (px > 0) s |= kSideLeft;
    if (px + 1 < px_count) s |= kSideRight;
    if (py > 0) s |= kSideTop;
    if (py + 1 < py_count) s |= kSideBottom;
    return s;
}

BorderRefit::BorderRefit(const float* U1, uint32_t m1, const float* U2, uint32_t m2, double border)
    : m1_(m1), m2_(m2), border_(border), gram_(16) {
    if (!(border >= 0) || !std::isfinite(border))
        throw std::invalid_argument("border refit: the border weight must be finite and >= 0");
    if (m1 == 0 || m2 == 0) throw std::invalid_argument("border refit: empty patch");
    const uint64_t q = uint64_t(m1) * m2;
    phi_.resize(q * q);
    for (uint32_t y = 0; y < m2; ++y)
        for (uint32_t x = 0; x < m1; ++x)
            for (uint32_t i2 = 0; i2 < m2; ++i2)
                for (uint32_t i1 = 0; i1 < m1; ++i1)
                    phi_[(x + uint64_t(m1) * y) * q + i1 + uint64_t(m1) * i2] =
                        double(U1[x + uint64_t(m1) * i1]) * double(U2[y + uint64_t(m2) * i2]);
}

const std::vector<double>& BorderRefit::gram(unsigned sides) const {
    std::vector<double>& M = gram_[sides & 15];
    if (!M.empty()) return M;
    const uint64_t q = uint64_t(m1_) * m2_;
    M.assign(q * q, 0.0);
    for (uint32_t y = 0; y < m2_; ++y)
        for (uint32_t x = 0; x < m1_; ++x) {
            const bool on = ((sides & kSideLeft) && x == 0) || ((sides & kSideRight) && x + 1 == m1_) ||
                            ((sides & kSideTop) && y == 0) || ((sides & kSideBottom) && y + 1 == m2_);
            const double w = on ? 1.0 + border_ : 1.0;
            const double* f = phi_.data() + (x + uint64_t(m1_) * y) * q;
            for (uint64_t b = 0; b < q; ++b)
                for (uint64_t a = 0; a < q; ++a) M[a + q * b] += w * f[a] * f[b];
        }
    return M;
}

void BorderRefit::refit(unsigned sides, const uint32_t* loc, size_t n, const float* S, double* values) const {
    const uint64_t q = uint64_t(m1_) * m2_;
    for (size_t i = 0; i < n; ++i) values[i] = S[loc[i]];
    if (border_ == 0 || (sides & 15) == 0 || n == 0) return;
    const std::vector<double>& M = gram(sides);
    // Coefficients grouped by angular column.
    std::vector<size_t> order(n);
    for (size_t i = 0; i < n; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return loc[a] < loc[b]; });
    std::vector<double> G, x;
    for (size_t g = 0; g < n;) {
        const uint64_t col = loc[order[g]] / q;
        size_t h = g;
        while (h < n && loc[order[h]] / q == col) ++h;
        const size_t k = h - g;
        const float* s = S + col * q;
        G.assign(k * k, 0.0);
        x.assign(k, 0.0);
        for (size_t i = 0; i < k; ++i) {
            const uint64_t e = loc[order[g + i]] % q;
            for (size_t j = 0; j <= i; ++j) G[i + k * j] = M[e + q * (loc[order[g + j]] % q)];
            for (uint64_t f = 0; f < q; ++f) x[i] += M[e + q * f] * double(s[f]);
        }
        // Cholesky of the lower triangle, then the two triangular solves.
        bool ok = true;
        for (size_t j = 0; j < k && ok; ++j) {
            double d = G[j + k * j];
            for (size_t t = 0; t < j; ++t) d -= G[j + k * t] * G[j + k * t];
            if (!(d > 1e-12)) {
                ok = false;
                break;
            }
            d = std::sqrt(d);
            G[j + k * j] = d;
            for (size_t i = j + 1; i < k; ++i) {
                double v = G[i + k * j];
                for (size_t t = 0; t < j; ++t) v -= G[i + k * t] * G[j + k * t];
                G[i + k * j] = v / d;
            }
        }
        if (ok) {
            for (size_t i = 0; i < k; ++i) {
                for (size_t t = 0; t < i; ++t) x[i] -= G[i + k * t] * x[t];
                x[i] /= G[i + k * i];
            }
            for (size_t i = k; i-- > 0;) {
                for (size_t t = i + 1; t < k; ++t) x[i] -= G[t + k * i] * x[t];
                x[i] /= G[i + k * i];
            }
            for (size_t i = 0; i < k; ++i) values[order[g + i]] = x[i];
        }
        g = h;
    }
}

std::vector<Material> refit_border(const std::function<std::unique_ptr<Kernels>()>& make_kernels,
                                   const Material& m, const std::vector<uint32_t>& slots, const PatchReader& read,
                                   uint32_t batch, const std::vector<double>& borders, unsigned drop_bits) {
    for (double border : borders)
        if (!(border >= 0) || !std::isfinite(border))
            throw std::invalid_argument("border refit: the border weight must be finite and >= 0");
    std::vector<Material> out(borders.size(), m);
    std::vector<size_t> active;  // the weights > 0 (0 returns m unchanged)
    for (size_t b = 0; b < borders.size(); ++b)
        if (borders[b] > 0) active.push_back(b);
    if (active.empty()) return out;
    if (batch == 0) throw std::invalid_argument("border refit: batch = 0 patches");
    const size_t C = m.channels.size();
    if (slots.size() != C) throw std::invalid_argument("border refit: one reader slot per channel expected");
    const uint32_t P = m.patch_count();
    std::vector<std::unique_ptr<Kernels>> kernels;
    // fits[b][c][k]: the least squares of weight borders[active[b]], channel c, member k.
    std::vector<std::vector<std::vector<BorderRefit>>> fits(active.size(), std::vector<std::vector<BorderRefit>>(C));
    std::vector<std::vector<uint64_t>> start(C);
    uint64_t N = 0;
    for (size_t c = 0; c < C; ++c) {
        const SparseChannel& ch = m.channels[c];
        const Ensemble& e = ch.ensemble;
        if (slots[c] > 2) throw std::invalid_argument("border refit: channel slot > 2");
        if (ch.counts.size() != P || ch.membership.size() != P)
            throw std::invalid_argument(std::string("border refit: channel ") + ch.name +
                                        " does not have one count and membership per patch");
        if (e.shape.m1 != m.m1 || e.shape.m2 != m.m2)
            throw std::invalid_argument(std::string("border refit: channel ") + ch.name +
                                        "'s dictionaries do not have the material's patch size");
        N = e.shape.size();
        kernels.push_back(make_kernels());
        kernels.back()->set_ensemble(e);
        for (size_t b = 0; b < active.size(); ++b)
            for (uint32_t k = 0; k < e.K; ++k)
                fits[b][c].emplace_back(mode_matrix(e, 0, k), e.shape.m1, mode_matrix(e, 1, k), e.shape.m2,
                                        borders[active[b]]);
        start[c].assign(P + 1, 0);
        for (uint32_t p = 0; p < P; ++p) start[c][p + 1] = start[c][p] + ch.counts[p];
        if (start[c][P] != ch.locations.size() || ch.values.size() != ch.locations.size())
            throw std::invalid_argument(std::string("border refit: channel ") + ch.name +
                                        "'s counts do not match its coefficients");
    }
    std::array<bool, 3> used{false, false, false};
    for (uint32_t s : slots) used[s] = true;
    std::vector<float> S;
    std::vector<double> v;
    for_each_patch_batch(read, used, N, P, batch, [&](uint32_t first, uint32_t n, float* const ptrs[3]) {
        for (size_t c = 0; c < C; ++c) {
            const SparseChannel& ch = m.channels[c];
            const uint64_t K = ch.ensemble.K, core = ch.ensemble.core_size();
            S.resize(uint64_t(n) * K * core);
            kernels[c]->project(ptrs[slots[c]], n, S.data());
            for (uint32_t i = 0; i < n; ++i) {
                const uint32_t p = first + i, k = ch.membership[p];
                const uint64_t a = start[c][p], cnt = start[c][p + 1] - a;
                if (cnt == 0) continue;
                if (k >= K) throw std::invalid_argument("border refit: a membership beyond the ensemble");
                v.resize(cnt);
                for (size_t b = 0; b < active.size(); ++b) {
                    fits[b][c][k].refit(patch_sides(p, m.patches_x(), m.patches_y()), ch.locations.data() + a, cnt,
                                        S.data() + (uint64_t(i) * K + k) * core, v.data());
                    std::vector<uint16_t>& values = out[active[b]].channels[c].values;
                    for (uint64_t j = 0; j < cnt; ++j) values[a + j] = float_to_half(float(v[j]));
                }
            }
        }
    });
    for (size_t b : active) {
        // Zeros dropped (a zero value adds nothing), then the canonical order of spec 6.8.
        for (SparseChannel& ch : out[b].channels) {
            uint64_t at = 0, kept = 0;
            for (uint16_t& n : ch.counts) {
                uint16_t nonzero = 0;
                for (uint64_t j = at; j < at + n; ++j)
                    if ((ch.values[j] & 0x7fff) != 0) {
                        ch.locations[kept] = ch.locations[j];
                        ch.values[kept++] = ch.values[j];
                        ++nonzero;
                    }
                at += n;
                n = nonzero;
            }
            ch.locations.resize(kept);
            ch.values.resize(kept);
        }
        out[b] = drop_bits ? quantise_values(out[b], drop_bits) : canonical_order(out[b]);
    }
    return out;
}

Material refit_border(const std::function<std::unique_ptr<Kernels>()>& make_kernels, const Material& m,
                      const std::vector<uint32_t>& slots, const PatchReader& read, uint32_t batch, double border,
                      unsigned drop_bits) {
    return std::move(refit_border(make_kernels, m, slots, read, batch, std::vector<double>{border}, drop_bits)[0]);
}

}  // namespace btfz::engine
