// The v1.3 quantised values of the layered encoding (spec section 6.10): what the writer and the
// checking reader share. Values are quantised in the f16 bit domain, so decoding is integer
// arithmetic, the same on every platform: a patch's scale is the f16 bit pattern of its largest
// |value|; a code's k (bits 0..6) counts steps of 2^d bit patterns below it, bit 7 is the sign.
#pragma once

#include <cstdint>

#include "btfz/half.hpp"

namespace btfz::quantised {

constexpr unsigned kMaxK = 127;

// The decoded f16 bits of `code` in a patch of scale `scale` (sign clear, finite, > 0) with d
// dropped bits, or -1 when k << d is not < scale (the magnitude would be <= 0: spec issue 8013).
inline int32_t decode(uint16_t scale, unsigned d, uint8_t code) {
    const uint32_t step = uint32_t(code & 0x7Fu) << d;
    if (step >= scale) return -1;
    return int32_t((uint32_t(code & 0x80u) << 8) | (scale - step));
}

// Informative (spec 6.10, "Encoding"): the code of f16 `bits` in a patch of `scale` (the largest
// magnitude of the patch), or -1 when the writer drops the coefficient. k is the bit-domain
// distance rounded to the nearest multiple of 2^d (halves to the larger magnitude); a magnitude
// below the smallest representable one (k past 127, or a result <= 0) becomes that smallest one
// when it is at least half of it, else the coefficient is dropped (the nearer of the two); a zero
// value is dropped.
inline int decode_magnitude(uint16_t scale, unsigned d, unsigned k) { return int(scale) - int(k << d); }
inline int encode(uint16_t scale, unsigned d, uint16_t bits) {
    const unsigned mag = bits & 0x7FFFu;
    if (mag == 0 || scale == 0 || mag > scale) return -1;
    const unsigned sign = (bits >> 8) & 0x80u;
    const unsigned k = (unsigned(scale - mag) + (1u << d >> 1) - (d ? 1u : 0u)) >> d;  // ties to the larger magnitude
    const unsigned kmax_valid = (unsigned(scale) - 1u) >> d;                              // k << d < scale
    const unsigned kmax = kmax_valid < kMaxK ? kmax_valid : kMaxK;
    if (k <= kmax) return int(sign | k);
    // Below the range: the smallest representable magnitude q, or nothing, whichever is nearer.
    const float q = half_to_float(uint16_t(decode_magnitude(scale, d, kmax)));
    const float v = half_to_float(uint16_t(mag));
    return 2.0f * v >= q ? int(sign | kmax) : -1;
}

}  // namespace btfz::quantised
