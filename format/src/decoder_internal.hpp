// Private to the checking reader (decoder*.cpp): the helpers its parts share and the one parser of
// channel records, used for META and EMET alike. The parts, by concern:
//   decoder.cpp          Report, open(), chunk loading (checksum, zstd), extras, read_chunk
//   decoder_header.cpp   header (spec section 3)
//   decoder_index.cpp    chunk index (section 5)
//   decoder_meta.cpp     META, NORM or NRMH, EMET, trai and their channel records (sections 6.1, 6.2, 6.12, 7.1, 7.2)
//   decoder_dicts.cpp    DICT, ENSR, attaching an external ensemble, orthonormality, hashing (6.3, 6.4, 7.3)
//   decoder_streams.cpp  stream table, tiles, the whole material (6.5, 6.6, 6.8)
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>

#include "btfz/layout.hpp"
#include "bytes.hpp"
#include "decoder.hpp"

namespace btfz::decoding {
using namespace layout;
using bytes::f32;
using bytes::u16;
using bytes::u32;
using bytes::u64;

inline std::string fourcc_name(uint32_t t) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const char c = char((t >> (8 * i)) & 0xFF);
        s += (c >= 0x20 && c < 0x7F) ? c : '?';
    }
    return s;
}
inline bool is_letter(uint8_t c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); }
inline bool valid_name(uint8_t c) { return c == 'Y' || c == 'U' || c == 'V' || c == 'R' || c == 'G' || c == 'B'; }
inline std::string num(uint64_t v) { return std::to_string(v); }

inline bool valid_utf8(const std::string& s) {
    size_t i = 0;
    while (i < s.size()) {
        const uint8_t c = uint8_t(s[i]);
        const size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (len == 0 || i + len > s.size()) return false;
        for (size_t k = 1; k < len; ++k)
            if ((uint8_t(s[i + k]) & 0xC0) != 0x80) return false;
        i += len;
    }
    return true;
}
inline std::string hash_hex_u32(uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%08X", v);
    return b;
}

inline bool material_type(uint32_t t) {
    return t == kMETA || t == kNORM || t == kDICT || t == kDICJ || t == kENSR || t == kMEMB || t == kCNTS || t == kLOCS ||
           t == kVALS || t == kLAYL || t == kLAYV || t == kLAYQ || t == kCHRM || t == kNRMH;
}
inline bool ensemble_type(uint32_t t) { return t == kEMET || t == kDICT || t == kDICJ; }
inline bool dict_type(uint32_t t) { return t == kDICT || t == kDICJ; }
inline bool stream_type(uint32_t t) {
    return t == kMEMB || t == kCNTS || t == kLOCS || t == kVALS || t == kLAYL || t == kLAYV || t == kLAYQ;
}
// LAYL and LAYV (spec 6.8) or LAYQ (6.10) take the slots of LOCS and VALS: a tile has one location
// and one value chunk.
inline int stream_of(uint32_t t) {
    return t == kMEMB ? kStreamMemb : t == kCNTS ? kStreamCnts : (t == kLOCS || t == kLAYL) ? kStreamLocs : kStreamVals;
}
constexpr uint32_t kStreamTypes[4] = {kMEMB, kCNTS, kLOCS, kVALS};

// The fuzz build skips checksum comparisons (as PNG fuzzers skip CRCs), so mutated inputs reach
// the checks behind them instead of stopping at the first CRC.
#ifdef BTFZ_FUZZING_IGNORE_CHECKSUMS
inline bool checksum_ok(uint32_t, uint32_t) { return true; }
#else
inline bool checksum_ok(uint32_t stored, uint32_t computed) { return stored == computed; }
#endif

// A channel record (META section 6.1, EMET section 7.1): the fields both kinds have; error_model
// and fp16 stay 0 / false for EMET, where those bytes are reserved.
struct ChannelRecord {
    char name = 0;
    uint8_t error_model = 0;
    bool fp16 = false;
    uint32_t joint_rank = 0;  // spec 6.9, minor >= 2
    uint32_t tau = 0;
    float epsilon = 0;
};
enum class RecordOf { Meta, Emet };
// Reports a problem at byte `pos` of the chunk's uncompressed payload.
using RecordFail = std::function<void(int id, Severity s, uint64_t pos, const std::string& msg)>;
// Checks and reads record `c` of `kind` at byte `o` of the payload `p`: name (valid, not one of
// `earlier`, fatal), error model (META), reserved bytes (unless newer_minor), tau (<= 65535 and
// <= core_size: m1 m2 nL nV, or m1 m2 r when joint), epsilon (finite, >= 0).
// From minor version 2 the record's u32 at offset 12 is the channel's joint_rank (spec 6.9): 0
// separable, 1..nL nV joint (else fatal 5012); below 1.2 it is reserved (5006). tau is checked
// against the channel's core: m1 m2 nL nV (separable) or m1 m2 r (joint).
ChannelRecord parse_channel_record(const uint8_t* p, uint64_t o, uint32_t c, RecordOf kind, const std::string& earlier,
                                   const Shape& shape, uint16_t minor, bool newer_minor, const RecordFail& fail);

}  // namespace btfz::decoding
