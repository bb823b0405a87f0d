// Little-endian scalar access (spec section "Conventions"), independent of the host byte order.
#pragma once

#include <cstdint>
#include <cstring>
#include <vector>

namespace btfz::bytes {

inline uint16_t u16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
inline uint32_t u24(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16; }
inline uint32_t u32(const uint8_t* p) { return u24(p) | uint32_t(p[3]) << 24; }
inline uint64_t u64(const uint8_t* p) { return uint64_t(u32(p)) | uint64_t(u32(p + 4)) << 32; }
inline float f32(const uint8_t* p) {
    const uint32_t x = u32(p);
    float f;
    std::memcpy(&f, &x, 4);
    return f;
}

inline void set_u16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
inline void set_u24(uint8_t* p, uint32_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); p[2] = uint8_t(v >> 16); }
inline void set_u32(uint8_t* p, uint32_t v) { set_u24(p, v); p[3] = uint8_t(v >> 24); }
inline void set_u64(uint8_t* p, uint64_t v) { set_u32(p, uint32_t(v)); set_u32(p + 4, uint32_t(v >> 32)); }

// Appends to a growing payload.
struct Out {
    std::vector<uint8_t> b;
    void u8(uint8_t v) { b.push_back(v); }
    void u16(uint16_t v) { size_t n = grow(2); set_u16(&b[n], v); }
    void u32(uint32_t v) { size_t n = grow(4); set_u32(&b[n], v); }
    void u64(uint64_t v) { size_t n = grow(8); set_u64(&b[n], v); }
    void f32(float f) { uint32_t x; std::memcpy(&x, &f, 4); u32(x); }
    void raw(const void* p, size_t n) { const uint8_t* c = static_cast<const uint8_t*>(p); b.insert(b.end(), c, c + n); }
    size_t grow(size_t n) { size_t o = b.size(); b.resize(o + n); return o; }
};

}  // namespace btfz::bytes
