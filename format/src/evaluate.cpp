// Texel reconstruction X[i1,i2,l,v] = sum_z s_z U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4] (spec
// section 8.1) and the nearest-two angular interpolation of SparseBTF supplement Eq. 1 (spec 8.3).
#include "btfz/evaluate.hpp"

#include <stdexcept>
#include <string>

#include "btfz/colour.hpp"
#include "btfz/half.hpp"
#include "btfz/interp.hpp"

namespace btfz {

Evaluator::Evaluator(const Material& m) : m_(m), first_(m.channels.size()) {
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const auto& counts = m.channels[c].counts;
        first_[c].assign(counts.size() + 1, 0);
        for (size_t p = 0; p < counts.size(); ++p) first_[c][p + 1] = first_[c][p] + counts[p];
    }
    init();
}

Evaluator::Evaluator(const Material& m, PatchLookup lookup) : m_(m), lookup_(std::move(lookup)) { init(); }

void Evaluator::init() {
    const char* names = m_.pre.yuv ? "YUV" : "RGB";
    for (size_t c = 0; c < m_.channels.size(); ++c)
        for (int k = 0; k < 3; ++k)
            if (m_.channels[c].name == names[k]) slot_[k] = int(c);
    div_m1_ = Divider(m_.m1);
    div_m2_ = Divider(m_.m2);
    div_nL_ = Divider(uint32_t(m_.lights.size()));
    light_vec_ = direction_vectors(m_.lights);
    view_vec_ = direction_vectors(m_.views);
}

PatchView Evaluator::view(size_t c, uint32_t p) const {
    PatchView pv;
    if (lookup_) {
        if (!lookup_(c, p, pv))
            throw NotResident(p, "btfz: patch " + std::to_string(p) + " (channel " + m_.channels[c].name +
                                     ") is not resident: load its tile first");
        return pv;
    }
    const SparseChannel& ch = m_.channels[c];
    const uint64_t q0 = first_[c][p];
    pv.k = ch.membership[p];
    pv.count = uint32_t(first_[c][p + 1] - q0);
    pv.locations = ch.locations.data() + q0;
    pv.values = ch.values.data() + q0;
    return pv;
}

bool Evaluator::resident(uint32_t patch) const {
    if (!lookup_) return patch < m_.patch_count();
    PatchView pv;
    for (size_t c = 0; c < m_.channels.size(); ++c)
        if (!lookup_(c, patch, pv)) return false;
    return true;
}

float Evaluator::value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
    const SparseChannel& ch = m_.channels.at(c);
    const Ensemble& e = ch.ensemble;
    const uint32_t m1 = m_.m1, m2 = m_.m2, nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    if (x >= m_.width || y >= m_.height || l >= nL || v >= nV) throw std::out_of_range("btfz: texel or direction index");
    const PatchView pv = view(c, patch_of(x, y));
    const uint32_t k = pv.k;
    const uint32_t i1 = x % m1, i2 = y % m2;
    const float* U1 = &e.mode[0][size_t(k) * m1 * m1];
    const float* U2 = &e.mode[1][size_t(k) * m2 * m2];
    const float* U3 = &e.mode[2][size_t(k) * nL * nL];
    const float* U4 = &e.mode[3][size_t(k) * nV * nV];
    float sum = 0;
    for (uint32_t q = 0; q < pv.count; ++q) {
        const uint32_t idx = pv.locations[q];
        const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
        const uint32_t r2 = div_m2_.quot(r1), l2 = r1 - r2 * m2;
        const uint32_t l4 = div_nL_.quot(r2), l3 = r2 - l4 * nL;
        // Column-major U(j,k)[row, atom] = mode[j][k n^2 + atom n + row] (model.hpp).
        sum += half_to_float(pv.values[q]) * U1[l1 * m1 + i1] * U2[l2 * m2 + i2] * U3[size_t(l3) * nL + l] * U4[size_t(l4) * nV + v];
    }
    return sum;
}

void Evaluator::values4(size_t c, uint32_t x, uint32_t y, const uint32_t l[2], const uint32_t v[2], float out[2][2]) const {
    const SparseChannel& ch = m_.channels.at(c);
    const Ensemble& e = ch.ensemble;
    const uint32_t m1 = m_.m1, m2 = m_.m2, nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    const PatchView pv = view(c, patch_of(x, y));
    const uint32_t k = pv.k;
    const uint32_t i1 = x % m1, i2 = y % m2;
    const float* U1 = &e.mode[0][size_t(k) * m1 * m1];
    const float* U2 = &e.mode[1][size_t(k) * m2 * m2];
    const float* U3 = &e.mode[2][size_t(k) * nL * nL];
    const float* U4 = &e.mode[3][size_t(k) * nV * nV];
    float s00 = 0, s01 = 0, s10 = 0, s11 = 0;
    for (uint32_t q = 0; q < pv.count; ++q) {
        const uint32_t idx = pv.locations[q];
        const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
        const uint32_t r2 = div_m2_.quot(r1), l2 = r1 - r2 * m2;
        const uint32_t l4 = div_nL_.quot(r2), l3 = r2 - l4 * nL;
        const float b = half_to_float(pv.values[q]) * U1[l1 * m1 + i1] * U2[l2 * m2 + i2];
        const float* u3 = U3 + size_t(l3) * nL;
        const float* u4 = U4 + size_t(l4) * nV;
        const float a0 = b * u3[l[0]], a1 = b * u3[l[1]];
        s00 += a0 * u4[v[0]];
        s01 += a0 * u4[v[1]];
        s10 += a1 * u4[v[0]];
        s11 += a1 * u4[v[1]];
    }
    out[0][0] = s00;
    out[0][1] = s01;
    out[1][0] = s10;
    out[1][1] = s11;
}

bool Evaluator::has_rgb() const { return slot_[0] >= 0 && slot_[1] >= 0 && slot_[2] >= 0; }

float Evaluator::log_value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
    return denormalize(m_.pre, l + uint32_t(m_.lights.size()) * v, value(c, x, y, l, v));
}

void Evaluator::rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]) const {
    float c[3];
    for (int k = 0; k < 3; ++k) c[k] = slot_[k] >= 0 ? log_value(size_t(slot_[k]), x, y, l, v) : 0.f;
    log_channels_to_rgb(m_.pre, c, out);
}

float Evaluator::log_value_pairs(size_t c, uint32_t x, uint32_t y, const AngularPair& pl, const AngularPair& pv) const {
    float X[2][2];
    values4(c, x, y, pl.index, pv.index, X);
    float sum = 0;
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            const float w = pl.weight[a] * pv.weight[b];
            if (w != 0.f) sum += w * denormalize(m_.pre, pl.index[a] + uint32_t(m_.lights.size()) * pv.index[b], X[a][b]);
        }
    return sum;
}

float Evaluator::log_value_at(size_t c, uint32_t x, uint32_t y, Direction light, Direction view) const {
    if (x >= m_.width || y >= m_.height) throw std::out_of_range("btfz: texel index");
    return log_value_pairs(c, x, y, nearest_two(light_vec_, light), nearest_two(view_vec_, view));
}

void Evaluator::rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]) const {
    if (x >= m_.width || y >= m_.height) throw std::out_of_range("btfz: texel index");
    // The nearest two samples depend on the directions only: once for all channels.
    const AngularPair pl = nearest_two(light_vec_, light), pv = nearest_two(view_vec_, view);
    float c[3];
    for (int k = 0; k < 3; ++k) c[k] = slot_[k] >= 0 ? log_value_pairs(size_t(slot_[k]), x, y, pl, pv) : 0.f;
    log_channels_to_rgb(m_.pre, c, out);
}

}  // namespace btfz
