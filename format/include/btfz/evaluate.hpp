// CPU evaluation of a material (spec sections 8.1 "Reconstruction" to 8.3 "Angular
// interpolation"). This is the reference the engine's GPU decode is tested against.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <vector>

#include "btfz/interp.hpp"
#include "btfz/model.hpp"

namespace btfz {

// One coefficient decoded for evaluation: the value as float and the location's indices (spec 6.6)
// as the offsets the formula reads: o1 = l1 m1, o2 = l2 m2 (column starts in U(1), U(2)), then
// l3, l4 for a separable channel; for a joint angular channel (spec 6.9) l3 is the atom of the
// (nL nV) x r basis J and l4 is 0. 12 bytes, where the file stores 5: the decode then costs
// nothing per evaluation.
struct Term {
    float s;
    uint16_t o1, o2, l3, l4;
};
// Whether a shape's indices fit Term (m1^2, m2^2 at most 65536; nL, nV, or the joint rank r when
// joint_rank > 0, at most 65536).
bool terms_fit(const Shape& s, uint32_t joint_rank = 0);
// Terms of `count` coefficients of a channel of shape s (terms_fit(s, joint_rank) must hold):
// locations l1 + m1 (l2 + m2 (l3 + nL l4)) when joint_rank is 0, l1 + m1 (l2 + m2 l3) otherwise.
void decode_terms(const Shape& s, const uint32_t* locations, const uint16_t* values, size_t count, Term* out,
                  uint32_t joint_rank = 0);

// The coefficients of one patch of one channel: membership k and `count` (location, fp16 value)
// pairs, by decreasing |value| (spec 6.6); `terms`, when not null, the same coefficients decoded.
struct PatchView {
    uint32_t k = 0;
    uint32_t count = 0;
    const uint32_t* locations = nullptr;
    const uint16_t* values = nullptr;
    const Term* terms = nullptr;
};

// A texel whose patch is not in memory (streaming: its tile was not loaded).
struct NotResident : std::runtime_error {
    uint32_t patch;
    NotResident(uint32_t p, const std::string& what) : std::runtime_error(what), patch(p) {}
};

class Evaluator {
public:
    explicit Evaluator(const Material& m);  // keeps a reference; precomputes patch offsets
    // Coefficients supplied per patch by `lookup` (false: not resident, evaluation throws
    // NotResident); the material supplies everything else (its coefficient streams are not read).
    using PatchLookup = std::function<bool(size_t channel, uint32_t patch, PatchView& out)>;
    Evaluator(const Material& m, PatchLookup lookup);
    // Normalised-space value of channel c (index into m.channels) at texel (x, y), sampled light l, view v.
    float value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const;
    bool has_rgb() const;  // all three of Y, U, V (or R, G, B without the colour transform) present
    // Linear RGB at sampled directions. A missing channel counts as 0 in log-YUV (log-RGB) space.
    void rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]) const;
    // Linear RGB at arbitrary directions: Eq. 1 through interp.hpp.
    void rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]) const;
    // Denormalised (log-YUV) value of channel c interpolated between the nearest two lights and views.
    float log_value_at(size_t c, uint32_t x, uint32_t y, Direction light, Direction view) const;
    // The patch of texel (x, y) (p = px + patches_x py), and whether its coefficients are present
    // in every channel.
    uint32_t patch_of(uint32_t x, uint32_t y) const { return x / m_.m1 + m_.patches_x() * (y / m_.m2); }
    bool resident(uint32_t patch) const;

private:
    // Divisions by m1, m2, nL in the location decode (spec 6.6) as a multiplication by 1/d in
    // double: (n + 0.5) / d lies at least 0.5 / d from an integer and the product's error is below
    // 2^-28 for n, d < 2^24, so the truncation is exact. An integer division per term costs more than
    // the term's four multiplies.
    struct Divider {
        double inv = 1.0;
        explicit Divider(uint32_t d = 1) : inv(1.0 / double(d ? d : 1)) {}
        uint32_t quot(uint32_t n) const { return uint32_t((double(n) + 0.5) * inv); }
    };
    void init();
    // Patch p of texel (x, y) and the texel's place (i1, i2) in it, without integer division.
    void locate(uint32_t x, uint32_t y, uint32_t& p, uint32_t& i1, uint32_t& i2) const {
        if (x < (1u << 24) && y < (1u << 24)) {
            const uint32_t px = div_m1_.quot(x), py = div_m2_.quot(y);
            p = px + patches_x_ * py;
            i1 = x - px * m_.m1;
            i2 = y - py * m_.m2;
        } else {
            p = patch_of(x, y);
            i1 = x % m_.m1;
            i2 = y % m_.m2;
        }
    }
    PatchView view(size_t c, uint32_t p) const;
    // Channel c at patch p, texel place (i1, i2): X at sampled (l, v), and X at (l[a], v[b]) for
    // a, b in {0, 1} in one pass over the coefficients (each of the four sums formed exactly as
    // sum1 forms it, so Eq. 1 at a sampled direction is the sampled value bit for bit).
    float sum1(size_t c, uint32_t p, uint32_t i1, uint32_t i2, uint32_t l, uint32_t v) const;
    void sum4(size_t c, uint32_t p, uint32_t i1, uint32_t i2, const uint32_t l[2], const uint32_t v[2],
              float out[2][2]) const;
    // nearest_two of a light and a view; the last of each per thread is kept (frames and batches
    // repeat the same directions: the search reads every direction of the table).
    void pairs(Direction light, Direction view, AngularPair& pl, AngularPair& pv) const;
    float log_value_pairs(size_t c, uint32_t p, uint32_t i1, uint32_t i2, const AngularPair& pl, const AngularPair& pv) const;
    const Material& m_;
    PatchLookup lookup_;                        // empty: the material's own streams
    std::vector<std::vector<uint64_t>> first_;  // per channel: first coefficient of each patch
    int slot_[3] = {-1, -1, -1};                // channel index of Y, U, V (or R, G, B)
    Divider div_m1_, div_m2_, div_nL_;
    uint32_t patches_x_ = 0;
    std::vector<std::array<float, 3>> light_vec_, view_vec_;  // unit vectors of the direction tables
    // Per channel, modes 3 and 4 transposed: t3_[c][k nL^2 + l nL + l3] = U(3,k)[l, l3]. A query
    // fixes l and v, so its terms read one contiguous row (a few cache lines) instead of one line
    // per atom l3 spread over the whole matrix; the values are the same floats. A joint channel
    // (spec 6.9): t3_[c][(k A + j) r + a] = J(k)[j, a] with A = nL nV, j = l + nL v (the query's row
    // of J, r contiguous floats), t4_[c] empty. That copy costs 4 K A r bytes per channel; reading the
    // column-major J in place (stride A per atom) measured 2 to 6 times slower per evaluation at
    // 10 x 10 x 151 x 151, r 64 and 256.
    std::vector<std::vector<float>> t3_, t4_;
    std::vector<uint32_t> rank_;  // per channel: its ensemble's joint rank (0 separable)
    // Whole materials: per channel, the decoded terms (Term's fields) as a structure of arrays in
    // patch order (first_), so that eight terms' indices are two vector loads and the 8-wide path
    // gathers its dictionary entries directly (empty: the channel keeps the location decode).
    // Here the first two indices are l1, l2 themselves: the terms read U(1,k), U(2,k) through t1_, t2_.
    struct TermArrays {
        std::vector<float> s;
        std::vector<uint16_t> l1, l2, l3, l4;
    };
    std::vector<TermArrays> terms_;
    // Per channel, modes 1 and 2 transposed: t1_[c][(k m1 + i1) w1_ + l1] = U(1,k)[i1, l1] (the same
    // floats), rows of w1_ = max(16, m1) floats (zeros after m1): a texel's row is contiguous, and
    // with m1 <= 16 it is two 8-float registers that the AVX-512 loops index with a permute instead
    // of a gather. t2_, w2_ the same for mode 2.
    std::vector<std::vector<float>> t1_, t2_;
    uint32_t w1_ = 16, w2_ = 16;
    uint64_t id_ = 0;    // unique per evaluator (the keys of pairs()' per-thread memory)
    int simd_ = 0;  // the 8-wide term loops (CPU checked at construction): 1 AVX2, 2 AVX-512 VL as well; 0 scalar
};

}  // namespace btfz
