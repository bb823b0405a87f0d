// The v1.1 layered stream encoding of locations and values (spec section 6.8): what the writer
// and the checking reader share. A patch's magnitude-ordered coefficient list is cut into layers
// whose boundaries depend on the count alone; within a layer the coefficients are stored by
// ascending location, each location as the delta from the previous one of the layer (the first
// from 0), so zstd sees small numbers instead of nearly random 24-bit positions. The chunk payloads
// are byte planes (all low bytes, then the next ones), which keeps them exactly 3 N and 2 N bytes.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace btfz::layered {

// Layer boundaries of a patch's list: 0, 8, 32, 128, 512, ... (layer sizes 8, 24, 96, 384, ...), the
// last layer cut at the count. A prefix that ends on a boundary is a union of whole layers. Growing
// by 4 rather than 2 measured 0.2-0.3 bytes less per Y location with zstd (spec 6.8): fewer, larger
// layers give smaller deltas.
constexpr uint64_t kFirstLayer = 8;
inline uint64_t next_boundary(uint64_t b) { return b < kFirstLayer ? kFirstLayer : 4 * b; }

// Canonical order of a layered patch (spec 6.8): non-increasing |value| (the f16 bits without the
// sign), equal magnitudes by ascending location. Both the writer and the reader use it, so a
// layer's content determines its order.
inline bool canonical_before(uint16_t va, uint32_t la, uint16_t vb, uint32_t lb) {
    const uint16_t ma = va & 0x7fff, mb = vb & 0x7fff;
    return ma != mb ? ma > mb : la < lb;
}

// Splits n elements of `width` bytes (little-endian in `in`) into byte planes: plane j holds byte j
// of every element, elements in order.
inline void to_planes(const std::vector<uint8_t>& in, unsigned width, std::vector<uint8_t>& out) {
    const size_t n = in.size() / width;
    out.resize(in.size());
    for (size_t i = 0; i < n; ++i)
        for (unsigned j = 0; j < width; ++j) out[j * n + i] = in[i * width + j];
}

}  // namespace btfz::layered
