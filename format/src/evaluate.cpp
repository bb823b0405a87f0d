// Texel reconstruction X[i1,i2,l,v] = sum_z s_z U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4] (spec
// section 8.1; a joint angular channel, spec 6.9: sum_z s_z U1[i1,l1] U2[i2,l2] J[l + nL v, l3])
// and the nearest-two angular interpolation of SparseBTF supplement Eq. 1 (spec 8.3).
#include "btfz/evaluate.hpp"

#include <stdexcept>
#include <string>

#include "btfz/colour.hpp"
#include "btfz/half.hpp"
#include "btfz/interp.hpp"

namespace btfz {

bool terms_fit(const Shape& s, uint32_t joint_rank) {
    return uint64_t(s.m1) * s.m1 <= 65536 && uint64_t(s.m2) * s.m2 <= 65536 &&
           (joint_rank ? joint_rank <= 65536 : s.nL <= 65536 && s.nV <= 65536);
}

void decode_terms(const Shape& s, const uint32_t* locations, const uint16_t* values, size_t count, Term* out,
                  uint32_t joint_rank) {
    for (size_t q = 0; q < count; ++q) {
        uint32_t idx = locations[q];  // i1 + m1 (i2 + m2 (l + nL v)), joint: i1 + m1 (i2 + m2 l3)
        const uint32_t l1 = idx % s.m1; idx /= s.m1;
        const uint32_t l2 = idx % s.m2; idx /= s.m2;
        out[q].s = half_to_float(values[q]);
        out[q].o1 = uint16_t(l1 * s.m1);
        out[q].o2 = uint16_t(l2 * s.m2);
        out[q].l3 = uint16_t(joint_rank ? idx : idx % s.nL);
        out[q].l4 = uint16_t(joint_rank ? 0 : idx / s.nL);
    }
}

Evaluator::Evaluator(const Material& m) : m_(m), first_(m.channels.size()) {
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const auto& counts = m.channels[c].counts;
        first_[c].assign(counts.size() + 1, 0);
        for (size_t p = 0; p < counts.size(); ++p) first_[c][p + 1] = first_[c][p] + counts[p];
    }
    init();
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        // Only well-formed channels (as every file the reader accepts); others keep the plain path.
        const uint32_t r = rank_[c];
        const uint64_t bound = r ? uint64_t(m.m1) * m.m2 * r : m.shape().size();
        bool ok = terms_fit(m.shape(), r) && ch.locations.size() == ch.values.size();
        for (uint32_t x : ch.locations) ok = ok && x < bound;
        std::vector<Term> t;
        if (ok) {
            t.resize(ch.locations.size());
            decode_terms(m.shape(), ch.locations.data(), ch.values.data(), t.size(), t.data(), r);
        }
        terms_.push_back(std::move(t));
    }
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
    patches_x_ = m_.patches_x();
    light_vec_ = direction_vectors(m_.lights);
    view_vec_ = direction_vectors(m_.views);
    const uint64_t nL = m_.lights.size(), nV = m_.views.size();
    for (const SparseChannel& ch : m_.channels) {
        const Ensemble& e = ch.ensemble;
        rank_.push_back(e.joint_rank);
        if (e.joint()) {
            // J(k)[j, a] = mode[2][k A r + a A + j] (model.hpp), stored as rows: a query's pair j is
            // r contiguous floats.
            const uint64_t A = nL * nV, r = e.joint_rank;
            std::vector<float> a(e.mode[2].size());
            for (uint64_t k = 0; k < e.K && (k + 1) * A * r <= a.size(); ++k)
                for (uint64_t at = 0; at < r; ++at)
                    for (uint64_t j = 0; j < A; ++j) a[(k * A + j) * r + at] = e.mode[2][(k * r + at) * A + j];
            t3_.push_back(std::move(a));
            t4_.emplace_back();
            continue;
        }
        std::vector<float> a(e.mode[2].size()), b(e.mode[3].size());
        for (uint64_t k = 0; k < e.K && (k + 1) * nL * nL <= a.size(); ++k)
            for (uint64_t r = 0; r < nL; ++r)
                for (uint64_t c = 0; c < nL; ++c) a[k * nL * nL + r * nL + c] = e.mode[2][k * nL * nL + c * nL + r];
        for (uint64_t k = 0; k < e.K && (k + 1) * nV * nV <= b.size(); ++k)
            for (uint64_t r = 0; r < nV; ++r)
                for (uint64_t c = 0; c < nV; ++c) b[k * nV * nV + r * nV + c] = e.mode[3][k * nV * nV + c * nV + r];
        t3_.push_back(std::move(a));
        t4_.push_back(std::move(b));
    }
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
    if (c < terms_.size() && !terms_[c].empty()) pv.terms = terms_[c].data() + q0;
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
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);
    const PatchView pv = view(c, p);
    const uint32_t k = pv.k;
    const float* U1 = &e.mode[0][size_t(k) * m1 * m1];
    const float* U2 = &e.mode[1][size_t(k) * m2 * m2];
    if (rank_[c]) return joint_value(c, pv, U1 + i1, U2 + i2, l + nL * v);
    // Row l of U(3,k) and row v of U(4,k), contiguous (t3_, t4_).
    const float* U3l = &t3_[c][(size_t(k) * nL + l) * nL];
    const float* U4v = &t4_[c][(size_t(k) * nV + v) * nV];
    float sum = 0;
    if (pv.terms) {
        const float* V1 = U1 + i1;
        const float* V2 = U2 + i2;
        for (uint32_t q = 0; q < pv.count; ++q) {
            const Term& t = pv.terms[q];
            sum += t.s * V1[t.o1] * V2[t.o2] * U3l[t.l3] * U4v[t.l4];  // the same products as below
        }
        return sum;
    }
    for (uint32_t q = 0; q < pv.count; ++q) {
        const uint32_t idx = pv.locations[q];
        const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
        const uint32_t r2 = div_m2_.quot(r1), l2 = r1 - r2 * m2;
        const uint32_t l4 = div_nL_.quot(r2), l3 = r2 - l4 * nL;
        // Column-major U(j,k)[row, atom] = mode[j][k n^2 + atom n + row] (model.hpp).
        sum += half_to_float(pv.values[q]) * U1[l1 * m1 + i1] * U2[l2 * m2 + i2] * U3l[l3] * U4v[l4];
    }
    return sum;
}

void Evaluator::values4(size_t c, uint32_t x, uint32_t y, const uint32_t l[2], const uint32_t v[2], float out[2][2]) const {
    const SparseChannel& ch = m_.channels.at(c);
    const Ensemble& e = ch.ensemble;
    const uint32_t m1 = m_.m1, m2 = m_.m2, nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);
    const PatchView pv = view(c, p);
    const uint32_t k = pv.k;
    const float* U1 = &e.mode[0][size_t(k) * m1 * m1];
    const float* U2 = &e.mode[1][size_t(k) * m2 * m2];
    if (rank_[c]) {
        const uint32_t j[2][2] = {{l[0] + nL * v[0], l[0] + nL * v[1]}, {l[1] + nL * v[0], l[1] + nL * v[1]}};
        joint_values4(c, pv, U1 + i1, U2 + i2, j, out);
        return;
    }
    const float* U3a = &t3_[c][(size_t(k) * nL + l[0]) * nL];
    const float* U3b = &t3_[c][(size_t(k) * nL + l[1]) * nL];
    const float* U4a = &t4_[c][(size_t(k) * nV + v[0]) * nV];
    const float* U4b = &t4_[c][(size_t(k) * nV + v[1]) * nV];
    float s00 = 0, s01 = 0, s10 = 0, s11 = 0;
    if (pv.terms) {
        const float* V1 = U1 + i1;
        const float* V2 = U2 + i2;
        for (uint32_t q = 0; q < pv.count; ++q) {
            const Term& t = pv.terms[q];
            const float b = t.s * V1[t.o1] * V2[t.o2];
            const float a0 = b * U3a[t.l3], a1 = b * U3b[t.l3];
            s00 += a0 * U4a[t.l4];
            s01 += a0 * U4b[t.l4];
            s10 += a1 * U4a[t.l4];
            s11 += a1 * U4b[t.l4];
        }
        out[0][0] = s00;
        out[0][1] = s01;
        out[1][0] = s10;
        out[1][1] = s11;
        return;
    }
    for (uint32_t q = 0; q < pv.count; ++q) {
        const uint32_t idx = pv.locations[q];
        const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
        const uint32_t r2 = div_m2_.quot(r1), l2 = r1 - r2 * m2;
        const uint32_t l4 = div_nL_.quot(r2), l3 = r2 - l4 * nL;
        const float b = half_to_float(pv.values[q]) * U1[l1 * m1 + i1] * U2[l2 * m2 + i2];
        const float a0 = b * U3a[l3], a1 = b * U3b[l3];
        s00 += a0 * U4a[l4];
        s01 += a0 * U4b[l4];
        s10 += a1 * U4a[l4];
        s11 += a1 * U4b[l4];
    }
    out[0][0] = s00;
    out[0][1] = s01;
    out[1][0] = s10;
    out[1][1] = s11;
}

// Joint angular channel (spec 6.9): X = sum s U1[i1, l1] U2[i2, l2] J[l + nL v, l3]. V1 = U1 + i1,
// V2 = U2 + i2 (column starts are the terms' o1, o2); the products are formed in the order of the
// separable path's first three factors, so values4 and value agree bit for bit.
float Evaluator::joint_value(size_t c, const PatchView& pv, const float* V1, const float* V2, uint32_t j) const {
    const uint32_t m1 = m_.m1, m2 = m_.m2, r = rank_[c];
    const uint64_t A = uint64_t(m_.lights.size()) * m_.views.size();
    const float* Jj = &t3_[c][(uint64_t(pv.k) * A + j) * r];  // row j of J(k), r floats
    float sum = 0;
    if (pv.terms) {
        for (uint32_t q = 0; q < pv.count; ++q) {
            const Term& t = pv.terms[q];
            sum += t.s * V1[t.o1] * V2[t.o2] * Jj[t.l3];
        }
        return sum;
    }
    for (uint32_t q = 0; q < pv.count; ++q) {
        const uint32_t idx = pv.locations[q];  // l1 + m1 (l2 + m2 l3)
        const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
        const uint32_t l3 = div_m2_.quot(r1), l2 = r1 - l3 * m2;
        sum += half_to_float(pv.values[q]) * V1[l1 * m1] * V2[l2 * m2] * Jj[l3];
    }
    return sum;
}

void Evaluator::joint_values4(size_t c, const PatchView& pv, const float* V1, const float* V2, const uint32_t j[2][2],
                              float out[2][2]) const {
    const uint32_t m1 = m_.m1, m2 = m_.m2, r = rank_[c];
    const uint64_t A = uint64_t(m_.lights.size()) * m_.views.size();
    const float* J = &t3_[c][uint64_t(pv.k) * A * r];
    const float *J00 = J + uint64_t(j[0][0]) * r, *J01 = J + uint64_t(j[0][1]) * r;
    const float *J10 = J + uint64_t(j[1][0]) * r, *J11 = J + uint64_t(j[1][1]) * r;
    float s00 = 0, s01 = 0, s10 = 0, s11 = 0;
    if (pv.terms) {
        for (uint32_t q = 0; q < pv.count; ++q) {
            const Term& t = pv.terms[q];
            const float b = t.s * V1[t.o1] * V2[t.o2];
            s00 += b * J00[t.l3];
            s01 += b * J01[t.l3];
            s10 += b * J10[t.l3];
            s11 += b * J11[t.l3];
        }
    } else {
        for (uint32_t q = 0; q < pv.count; ++q) {
            const uint32_t idx = pv.locations[q];
            const uint32_t r1 = div_m1_.quot(idx), l1 = idx - r1 * m1;
            const uint32_t l3 = div_m2_.quot(r1), l2 = r1 - l3 * m2;
            const float b = half_to_float(pv.values[q]) * V1[l1 * m1] * V2[l2 * m2];
            s00 += b * J00[l3];
            s01 += b * J01[l3];
            s10 += b * J10[l3];
            s11 += b * J11[l3];
        }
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
