// The checking reader core: every rule of spec/btfz-v1.md, in the order a reader meets them.
// Sizes from the file are compared with what the metadata implies before anything is allocated.
#include "decoder.hpp"

#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "btfz/half.hpp"
#include "btfz/layout.hpp"
#include "bytes.hpp"
#include "crc32c.hpp"
#include "json.hpp"
#include "layered.hpp"
#include "sha256.hpp"

namespace btfz {
namespace {
using namespace layout;
using bytes::f32;
using bytes::u16;
using bytes::u32;
using bytes::u64;

ErrorKind kind_of(int id) {
    switch (id) {
        case issue::kFileTooShort: case issue::kTruncated: return ErrorKind::Truncated;
        case issue::kBadIdentifier: case issue::kTranslatedIdentifier: case issue::kHeaderChecksum:
        case issue::kUnknownKind: return ErrorKind::BadHeader;
        case issue::kUnsupportedMajor: return ErrorKind::Version;
        case issue::kReaderLimit: return ErrorKind::Limits;
        case issue::kUnknownCritical: return ErrorKind::Unsupported;
        case issue::kEnsembleNotFound: return ErrorKind::MissingEnsemble;
        default: return ErrorKind::Corrupt;
    }
}

std::string fourcc_name(uint32_t t) {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const char c = char((t >> (8 * i)) & 0xFF);
        s += (c >= 0x20 && c < 0x7F) ? c : '?';
    }
    return s;
}
bool is_letter(uint8_t c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); }
bool valid_name(uint8_t c) { return c == 'Y' || c == 'U' || c == 'V' || c == 'R' || c == 'G' || c == 'B'; }
std::string num(uint64_t v) { return std::to_string(v); }

bool valid_utf8(const std::string& s) {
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
std::string hash_hex_u32(uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%08X", v);
    return b;
}

bool material_type(uint32_t t) {
    return t == kMETA || t == kNORM || t == kDICT || t == kENSR || t == kMEMB || t == kCNTS || t == kLOCS || t == kVALS ||
           t == kLAYL || t == kLAYV;
}
bool ensemble_type(uint32_t t) { return t == kEMET || t == kDICT; }
bool stream_type(uint32_t t) { return t == kMEMB || t == kCNTS || t == kLOCS || t == kVALS || t == kLAYL || t == kLAYV; }
// LAYL and LAYV (spec 6.8) take the slots of LOCS and VALS: a tile has one location and one value chunk.
int stream_of(uint32_t t) {
    return t == kMEMB ? kStreamMemb : t == kCNTS ? kStreamCnts : (t == kLOCS || t == kLAYL) ? kStreamLocs : kStreamVals;
}
const uint32_t kStreamTypes[4] = {kMEMB, kCNTS, kLOCS, kVALS};

// The fuzz build skips checksum comparisons (as PNG fuzzers skip CRCs), so mutated inputs reach
// the checks behind them instead of stopping at the first CRC.
#ifdef BTFZ_FUZZING_IGNORE_CHECKSUMS
bool checksum_ok(uint32_t, uint32_t) { return true; }
#else
bool checksum_ok(uint32_t stored, uint32_t computed) { return stored == computed; }
#endif
}  // namespace

void Report::add(int id, Severity s, const std::string& chunk, int64_t offset, const std::string& msg) {
    // Stopping mode throws without recording, so concurrent read_tile calls share no state.
    if (!collect_ && s != Severity::Warning)
        throw FormatError(kind_of(id), id, chunk, offset < 0 ? 0 : uint64_t(offset), msg);
    messages.push_back(Message{id, s, chunk, offset, msg});
    if (collect_ && s == Severity::Fatal) throw Stop{};
}

Decoder::Decoder(std::unique_ptr<Source> s, const ReadLimits& l, bool collect) : src(std::move(s)), lim(l), rep(collect) {}

std::string Decoder::label(size_t i) const {
    const ChunkInfo& c = chunks[i];
    std::string s = fourcc_name(c.type);
    if (c.channel != kNoChannel) {
        const size_t ch = c.channel;
        char n = '?';
        if (hdr.kind == kKindMaterial && ch < mat.channels.size()) n = mat.channels[ch].name;
        if (hdr.kind == kKindEnsemble && ch < ens.channels.size()) n = ens.channels[ch].name;
        s += n == '?' ? "[" + num(ch) + "]" : std::string("[") + n + "]";
    }
    if (c.tile != kNoTile) s += " tile " + num(c.tile);
    return s;
}

int64_t Decoder::at(size_t i, uint64_t pos) const {
    const ChunkInfo& c = chunks[i];
    return int64_t(c.compression == kCompressionNone ? c.offset + pos : c.offset);
}
std::string Decoder::where(size_t i, uint64_t pos) const {
    return chunks[i].compression == kCompressionNone ? "" : " (uncompressed byte " + num(pos) + ")";
}

std::vector<size_t> Decoder::of_type(uint32_t type) const {
    std::vector<size_t> r;
    for (size_t i = 0; i < chunks.size(); ++i)
        if (chunks[i].type == type && usable[i]) r.push_back(i);
    return r;
}

void Decoder::open() {
    parse_header();
    parse_index();
    if (hdr.kind == kKindMaterial) {
        parse_meta();
        parse_norm();
        std::vector<Ensemble*> into;
        for (auto& ch : mat.channels) into.push_back(&ch.ensemble);
        if (external) {
            parse_ensr();
        } else {
            if (!of_type(kENSR).empty())
                rep.add(issue::kEnsrPresence, Severity::Error, "ENSR", int64_t(chunks[of_type(kENSR)[0]].entry_offset),
                        "ENSR chunk in a material whose META says the ensemble is embedded");
            parse_dicts(mat.channels.size(), mat.K, mat.shape(), into);
        }
        build_stream_table();
    } else {
        parse_emet();
        std::vector<Ensemble*> into;
        for (auto& ch : ens.channels) into.push_back(&ch.ensemble);
        const Shape s = ens.channels[0].ensemble.shape;
        parse_dicts(ens.channels.size(), ens.channels[0].ensemble.K, s, into);
        parse_trai();
    }
}

void Decoder::parse_header() {
    const uint64_t size = src->size();
    uint8_t h[kHeaderBytes] = {};
    const size_t got = size_t(std::min<uint64_t>(size, kHeaderBytes));
    if (!src->read(0, h, got)) throw IoError("cannot read the header");
    const size_t cmp = std::min<size_t>(got, sizeof kIdentifier);
    if (std::memcmp(h, kIdentifier, cmp) != 0) {
        size_t first = 0;
        while (first < cmp && h[first] == kIdentifier[first]) ++first;
        // Recognise the damage done by text-mode transfers, so the message can say so.
        bool seven_bit = (h[0] == (kIdentifier[0] & 0x7F));
        bool crlf_to_lf = got >= 11 && std::memcmp(h + 8, "\x0A\x1A\x0A", 3) == 0 && std::memcmp(h, kIdentifier, 8) == 0;
        bool lf_to_crlf = got >= 12 && std::memcmp(h + 8, "\x0D\x0D\x0A", 3) == 0 && std::memcmp(h, kIdentifier, 8) == 0;
        bool lf_only = got >= 12 && std::memcmp(h, kIdentifier, 11) == 0 && h[11] == 0x0D;
        if (seven_bit || crlf_to_lf || lf_to_crlf || lf_only)
            rep.add(issue::kTranslatedIdentifier, Severity::Fatal, "header", int64_t(first),
                    seven_bit ? "identifier lost its high bits: the file went through a 7-bit transfer"
                              : "identifier damaged by newline translation: the file was transferred in text mode");
        rep.add(issue::kBadIdentifier, Severity::Fatal, "header", int64_t(first),
                "not a .btfz file: identifier differs at byte " + num(first) + " (expected AB 42 54 46 5A 20 31 BB 0D 0A 1A 0A)");
    }
    if (size < kHeaderBytes)
        rep.add(issue::kFileTooShort, Severity::Fatal, "header", int64_t(size),
                "file is " + num(size) + " bytes, shorter than the 64-byte header");
    hdr.major = u16(h + header::version_major);
    hdr.minor = u16(h + header::version_minor);
    hdr.kind = u32(h + header::kind);
    hdr.flags = u32(h + header::flags);
    hdr.file_bytes = u64(h + header::file_bytes);
    hdr.index_offset = u64(h + header::index_offset);
    hdr.chunk_count = u32(h + header::chunk_count);
    hdr.index_checksum = u32(h + header::index_checksum);
    hdr.header_checksum = u32(h + header::header_checksum);
    if (hdr.major != kVersionMajor)
        rep.add(issue::kUnsupportedMajor, Severity::Fatal, "header", header::version_major,
                "major version " + num(hdr.major) + ", this reader reads major version 1");
    const uint32_t crc = crc32c(h, header::header_checksum);
    if (!checksum_ok(hdr.header_checksum, crc))
        rep.add(issue::kHeaderChecksum, Severity::Fatal, "header", header::header_checksum,
                "header checksum is " + hash_hex_u32(hdr.header_checksum) + ", bytes 0..59 give " + hash_hex_u32(crc));
    newer_minor = hdr.minor > kReaderMinor;
    if (newer_minor)
        rep.add(issue::kNewerMinor, Severity::Warning, "header", header::version_minor,
                "minor version " + num(hdr.minor) + " is newer than 1." + num(kReaderMinor) +
                    ": reserved fields and unknown skippable chunks are ignored");
    if (hdr.kind != kKindMaterial && hdr.kind != kKindEnsemble)
        rep.add(issue::kUnknownKind, Severity::Fatal, "header", header::kind,
                "file kind " + num(hdr.kind) + ", expected 1 (material) or 2 (ensemble)");
    if (!newer_minor) {
        if (hdr.flags != 0)
            rep.add(issue::kHeaderReserved, Severity::Error, "header", header::flags,
                    "header flags are " + hash_hex_u32(hdr.flags) + ", expected 0 (reserved)");
        for (uint32_t i = header::reserved; i < header::header_checksum; ++i)
            if (h[i] != 0) {
                rep.add(issue::kHeaderReserved, Severity::Error, "header", i, "reserved header byte " + num(i) + " is not 0");
                break;
            }
    }
    if (hdr.file_bytes > size)
        rep.add(issue::kTruncated, Severity::Fatal, "file", int64_t(size),
                "file is truncated: " + num(size) + " bytes, the header says " + num(hdr.file_bytes));
    if (hdr.file_bytes < size)
        rep.add(issue::kTrailingBytes, Severity::Error, "file", int64_t(hdr.file_bytes),
                num(size - hdr.file_bytes) + " bytes after the end the header gives (" + num(hdr.file_bytes) + ")");
    extent = std::min(size, hdr.file_bytes);
}

void Decoder::parse_index() {
    const uint64_t io = hdr.index_offset, n = hdr.chunk_count;
    if (n > lim.max_chunks)
        rep.add(issue::kReaderLimit, Severity::Fatal, "header", header::chunk_count,
                num(n) + " chunks, more than this reader's limit of " + num(lim.max_chunks));
    if (io < kHeaderBytes || io > extent || n * kEntryBytes > extent - io)
        rep.add(issue::kIndexBounds, Severity::Fatal, "index", header::index_offset,
                "index of " + num(n) + " entries at byte " + num(io) + " does not lie between the header and the end of the file (" +
                    num(extent) + " bytes)");
    if (io % kAlignment != 0)
        rep.add(issue::kChunkAlignment, Severity::Error, "index", header::index_offset,
                "index offset " + num(io) + " is not a multiple of 64");
    std::vector<uint8_t> idx(size_t(n * kEntryBytes));
    if (!src->read(io, idx.data(), idx.size())) throw IoError("cannot read the chunk index");
    const uint32_t crc = crc32c(idx.data(), idx.size());
    if (!checksum_ok(hdr.index_checksum, crc))
        rep.add(issue::kIndexChecksum, Severity::Fatal, "index", int64_t(io),
                "index checksum is " + hash_hex_u32(hdr.index_checksum) + ", the index gives " + hash_hex_u32(crc));
    chunks.resize(size_t(n));
    usable.assign(size_t(n), true);
    uint64_t total = 0;
    for (size_t i = 0; i < n; ++i) {
        const uint8_t* e = &idx[i * kEntryBytes];
        ChunkInfo& c = chunks[i];
        c.type = u32(e + entry::type);
        c.channel = e[entry::channel];
        c.compression = e[entry::compression];
        c.flags = u16(e + entry::flags);
        c.tile = u32(e + entry::tile);
        c.checksum = u32(e + entry::checksum);
        c.offset = u64(e + entry::offset);
        c.stored_bytes = u64(e + entry::stored_bytes);
        c.uncompressed_bytes = u64(e + entry::uncompressed_bytes);
        c.entry_offset = io + i * kEntryBytes;
        const int64_t eo = int64_t(c.entry_offset);
        const std::string lab = "index entry " + num(i) + " (" + fourcc_name(c.type) + ")";
        if (!(is_letter(e[0]) && is_letter(e[1]) && is_letter(e[2]) && is_letter(e[3]))) {
            rep.add(issue::kBadChunkType, Severity::Error, lab, eo, "chunk type is not four ASCII letters");
            usable[i] = false;
            continue;
        }
        const bool known = hdr.kind == kKindMaterial ? material_type(c.type) : ensemble_type(c.type);
        const bool known_elsewhere = material_type(c.type) || ensemble_type(c.type);
        if (c.type == ktrai) {
            // known skippable in both kinds
        } else if (!known && known_elsewhere) {
            rep.add(issue::kChunkNotAllowed, Severity::Error, lab, eo,
                    fourcc_name(c.type) + " chunk in " + (hdr.kind == kKindMaterial ? "a material" : "an ensemble") + " file");
            usable[i] = false;
            continue;
        } else if (!known) {
            if (c.critical())
                rep.add(issue::kUnknownCritical, Severity::Fatal, lab, eo,
                        "unknown critical chunk type " + fourcc_name(c.type) + ": this reader cannot read the file");
            rep.add(issue::kUnknownSkippable, Severity::Warning, lab, eo, "unknown skippable chunk " + fourcc_name(c.type) + " ignored");
            extras.push_back(i);
        }
        if (c.compression > kCompressionZstd) {
            rep.add(issue::kUnknownCompression, Severity::Error, lab, eo + entry::compression,
                    "compression " + num(c.compression) + ", expected 0 (none) or 1 (zstd)");
            usable[i] = false;
        }
        if (c.flags != 0 && !newer_minor)
            rep.add(issue::kEntryReserved, Severity::Error, lab, eo + entry::flags, "reserved entry flags are not 0");
        if (c.offset > extent || c.stored_bytes > extent - c.offset) {
            rep.add(issue::kChunkBounds, Severity::Error, lab, eo + entry::offset,
                    "payload [" + num(c.offset) + ", +" + num(c.stored_bytes) + ") extends past the end of the file (" + num(extent) + " bytes)");
            usable[i] = false;
        } else if (c.stored_bytes > 0 && (c.offset < kHeaderBytes || (c.offset < io + n * kEntryBytes && c.offset + c.stored_bytes > io))) {
            rep.add(issue::kChunkOverlap, Severity::Error, lab, eo + entry::offset,
                    "payload at byte " + num(c.offset) + " overlaps the header or the index");
        }
        if (c.offset % kAlignment != 0)
            rep.add(issue::kChunkAlignment, Severity::Error, lab, eo + entry::offset,
                    "payload offset " + num(c.offset) + " is not a multiple of 64");
        if (c.compression == kCompressionNone && c.stored_bytes != c.uncompressed_bytes) {
            rep.add(issue::kStoredSizeMismatch, Severity::Error, lab, eo + entry::stored_bytes,
                    "uncompressed chunk with stored_bytes " + num(c.stored_bytes) + " != uncompressed_bytes " + num(c.uncompressed_bytes));
            usable[i] = false;
        }
        if (!usable[i]) continue;
        if (c.uncompressed_bytes > lim.max_chunk_bytes)
            rep.add(issue::kReaderLimit, Severity::Fatal, lab, eo + entry::uncompressed_bytes,
                    "uncompressed size " + num(c.uncompressed_bytes) + " exceeds this reader's limit of " + num(lim.max_chunk_bytes));
        total += c.uncompressed_bytes;
        if (total > lim.max_total_bytes)
            rep.add(issue::kReaderLimit, Severity::Fatal, lab, eo + entry::uncompressed_bytes,
                    "uncompressed sizes add up to more than this reader's limit of " + num(lim.max_total_bytes));
        if (!known && c.type != ktrai) continue;  // unknown skippable: channel and tile mean nothing to us
        const bool whole_file = c.type == kMETA || c.type == kNORM || c.type == kENSR || c.type == kEMET || c.type == ktrai;
        const bool bad_target = whole_file ? (c.channel != kNoChannel || c.tile != kNoTile)
                                           : c.type == kDICT ? (c.tile != kNoTile || c.channel == kNoChannel)
                                                             : (c.channel == kNoChannel || c.tile == kNoTile);
        if (bad_target) {
            rep.add(issue::kChunkTarget, Severity::Error, lab, eo + entry::channel,
                    fourcc_name(c.type) + (whole_file ? " must have channel 255 and tile 0xFFFFFFFF"
                                           : c.type == kDICT ? " must name a channel and have tile 0xFFFFFFFF"
                                                             : " must name a channel and a tile"));
            usable[i] = false;
        }
    }
    // Payloads must not overlap one another (zero-length payloads occupy nothing).
    std::vector<size_t> order;
    for (size_t i = 0; i < chunks.size(); ++i)
        if (chunks[i].stored_bytes > 0 && chunks[i].offset <= extent && chunks[i].stored_bytes <= extent - chunks[i].offset)
            order.push_back(i);
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
        return chunks[a].offset != chunks[b].offset ? chunks[a].offset < chunks[b].offset : a < b;
    });
    for (size_t k = 1; k < order.size(); ++k) {
        const ChunkInfo& p = chunks[order[k - 1]];
        const ChunkInfo& c = chunks[order[k]];
        if (c.offset < p.offset + p.stored_bytes)
            rep.add(issue::kChunkOverlap, Severity::Error, "index entry " + num(order[k]) + " (" + fourcc_name(c.type) + ")",
                    int64_t(c.entry_offset + entry::offset),
                    "payload at byte " + num(c.offset) + " overlaps the payload of index entry " + num(order[k - 1]));
    }
}

bool Decoder::load(size_t i, uint64_t expected, int size_issue, Severity sev, const std::string& why, std::vector<uint8_t>& out) {
    out.clear();
    if (!usable[i]) return false;
    const ChunkInfo& c = chunks[i];
    if (c.uncompressed_bytes != expected) {
        rep.add(size_issue, sev, label(i), int64_t(c.entry_offset + entry::uncompressed_bytes),
                "uncompressed size " + num(c.uncompressed_bytes) + ", expected " + num(expected) + " (" + why + ")");
        return false;
    }
    std::vector<uint8_t> buf;
    const uint8_t* p = src->view(c.offset, size_t(c.stored_bytes));
    if (!p) {
        buf.resize(size_t(c.stored_bytes));  // bounded: the payload lies inside the file
        if (!src->read(c.offset, buf.data(), buf.size())) throw IoError("cannot read chunk " + label(i));
        p = buf.data();
    }
    const uint32_t crc = crc32c(p, size_t(c.stored_bytes));
    if (!checksum_ok(c.checksum, crc)) {
        rep.add(issue::kChunkChecksum, Severity::Error, label(i), int64_t(c.offset),
                "payload checksum " + hash_hex_u32(crc) + ", the index says " + hash_hex_u32(c.checksum));
        return false;
    }
    if (c.compression == kCompressionNone) {
        if (!buf.empty()) out = std::move(buf);
        else out.assign(p, p + c.stored_bytes);
        return true;
    }
    const unsigned long long content = ZSTD_getFrameContentSize(p, size_t(c.stored_bytes));
    const size_t frame = ZSTD_findFrameCompressedSize(p, size_t(c.stored_bytes));
    if (content != expected || ZSTD_isError(frame) || frame != c.stored_bytes) {
        rep.add(issue::kDecompression, Severity::Error, label(i), int64_t(c.offset),
                "payload is not one zstd frame of " + num(expected) + " bytes");
        return false;
    }
    out.resize(size_t(expected));
    const size_t r = ZSTD_decompress(out.data(), out.size(), p, size_t(c.stored_bytes));
    if (ZSTD_isError(r) || r != expected) {
        rep.add(issue::kDecompression, Severity::Error, label(i), int64_t(c.offset),
                std::string("zstd: ") + (ZSTD_isError(r) ? ZSTD_getErrorName(r) : "short output"));
        out.clear();
        return false;
    }
    return true;
}

void Decoder::parse_meta() {
    const std::vector<size_t> metas = of_type(kMETA);
    if (metas.size() != 1)
        rep.add(issue::kMetaCount, Severity::Fatal, "META", -1, metas.empty() ? "no META chunk" : num(metas.size()) + " META chunks, expected 1");
    const size_t mi = metas[0];
    const ChunkInfo& mc = chunks[mi];
    if (mc.uncompressed_bytes > kMetaMaxBytes || mc.uncompressed_bytes < kMetaFixedBytes)
        rep.add(issue::kMetaSize, Severity::Fatal, "META", int64_t(mc.entry_offset + entry::uncompressed_bytes),
                "META is " + num(mc.uncompressed_bytes) + " bytes, expected 64 to 16 MiB");
    std::vector<uint8_t> b;
    if (!load(mi, mc.uncompressed_bytes, issue::kMetaSize, Severity::Fatal, "", b)) throw Stop{};
    const uint8_t* p = b.data();
    auto fail = [&](int id, Severity s, uint64_t pos, const std::string& msg) { rep.add(id, s, "META", at(mi, pos), msg + where(mi, pos)); };
    Material& m = mat;
    m.width = u32(p + meta::width);
    m.height = u32(p + meta::height);
    m.m1 = u32(p + meta::m1);
    m.m2 = u32(p + meta::m2);
    const uint32_t nL = u32(p + meta::nL), nV = u32(p + meta::nV);
    m.K = u32(p + meta::K);
    const uint32_t C = u32(p + meta::channel_count);
    const uint32_t tx = u32(p + meta::tile_patches_x), ty = u32(p + meta::tile_patches_y);
    const char* names[] = {"width", "height", "m1", "m2", "nL", "nV", "K"};
    for (uint32_t f = 0; f < 7; ++f)
        if (u32(p + 4 * f) == 0) fail(issue::kMetaDimensions, Severity::Fatal, 4 * f, std::string(names[f]) + " is 0");
    const uint64_t shape_size = uint64_t(m.m1) * m.m2 * nL * nV;
    if (shape_size >= kMaxShapeSize)
        fail(issue::kMetaDimensions, Severity::Fatal, meta::m1, "m1*m2*nL*nV = " + num(shape_size) + ", must be < 2^24 (three-byte locations)");
    if (m.K > kMaxK) fail(issue::kMetaDimensions, Severity::Fatal, meta::K, "K = " + num(m.K) + ", at most 256 (one-byte membership)");
    const uint64_t patches = uint64_t((uint64_t(m.width) + m.m1 - 1) / m.m1) * ((uint64_t(m.height) + m.m2 - 1) / m.m2);
    if (patches > 0xFFFFFFFFull) fail(issue::kMetaDimensions, Severity::Fatal, meta::width, num(patches) + " patches, at most 2^32-1");
    if (tx == 0 || ty == 0) fail(issue::kMetaDimensions, Severity::Fatal, tx == 0 ? meta::tile_patches_x : meta::tile_patches_y, "tile size is 0");
    if (C == 0 || C > kMaxChannels) fail(issue::kMetaChannels, Severity::Fatal, meta::channel_count, num(C) + " channels, expected 1 to 3");
    const uint64_t fixed = kMetaFixedBytes + uint64_t(kMetaChannelBytes) * C + 8ull * (uint64_t(nL) + nV);
    if (b.size() < fixed + 8)
        fail(issue::kMetaSize, Severity::Fatal, 0, "META is " + num(b.size()) + " bytes, its channels and directions need " + num(fixed + 8));
    const uint32_t wl = u32(p + fixed);
    if (b.size() < fixed + 8 + uint64_t(wl))
        fail(issue::kMetaSize, Severity::Fatal, fixed, "writer text of " + num(wl) + " bytes runs past the end of META");
    const uint32_t sl = u32(p + fixed + 4 + wl);
    if (b.size() != fixed + 8 + uint64_t(wl) + sl)
        fail(issue::kMetaSize, Severity::Fatal, fixed + 4 + wl,
             "META is " + num(b.size()) + " bytes, its fields give " + num(fixed + 8 + uint64_t(wl) + sl));
    const uint32_t pre = u32(p + meta::preprocess);
    if ((pre & ~uint32_t(kPreKnown)) && !newer_minor) fail(issue::kMetaReserved, Severity::Error, meta::preprocess, "reserved pre-processing bits set");
    m.pre.log = pre & kPreLog;
    m.pre.yuv = pre & kPreYuv;
    m.pre.normalize = pre & kPreNormalize;
    m.pre.log_epsilon = f32(p + meta::log_epsilon);
    if (m.pre.log && !(std::isfinite(m.pre.log_epsilon) && m.pre.log_epsilon > 0))
        fail(issue::kMetaEpsilon, Severity::Error, meta::log_epsilon, "log epsilon must be finite and > 0");
    const uint32_t interp = u32(p + meta::interpolation);
    if (interp != kInterpNearestTwo)
        fail(issue::kMetaInterpolation, Severity::Error, meta::interpolation, "interpolation scheme " + num(interp) + ", expected 0 (nearest two)");
    const uint32_t source = u32(p + meta::ensemble_source);
    if (source > kEnsembleExternal)
        fail(issue::kMetaEnsembleSource, Severity::Fatal, meta::ensemble_source, "ensemble source " + num(source) + ", expected 0 or 1");
    external = source == kEnsembleExternal;
    if (!newer_minor && (u32(p + meta::reserved) || u32(p + meta::reserved + 4)))
        fail(issue::kMetaReserved, Severity::Error, meta::reserved, "reserved META fields are not 0");
    m.channels.resize(C);
    for (uint32_t c = 0; c < C; ++c) {
        const uint64_t o = kMetaFixedBytes + uint64_t(kMetaChannelBytes) * c;
        SparseChannel& ch = m.channels[c];
        ch.name = char(p[o]);
        if (!valid_name(p[o])) fail(issue::kMetaChannels, Severity::Fatal, o, "channel " + num(c) + " name is not Y, U, V, R, G or B");
        for (uint32_t d = 0; d < c; ++d)
            if (m.channels[d].name == ch.name) fail(issue::kMetaChannels, Severity::Fatal, o, std::string("channel ") + ch.name + " appears twice");
        if (p[o + 1] > uint8_t(ErrorModel::Gram)) fail(issue::kMetaReserved, Severity::Error, o + 1, "error model " + num(p[o + 1]) + " is not defined");
        ch.error_model = ErrorModel(p[o + 1]);
        if (!newer_minor && ((p[o + 2] & ~1u) || p[o + 3] || u32(p + o + 12)))
            fail(issue::kMetaReserved, Severity::Error, o + 2, "reserved channel fields are not 0");
        ch.encoded_with_fp16 = p[o + 2] & 1;
        ch.tau = u32(p + o + 4);
        if (ch.tau > kMaxTau || ch.tau > shape_size)
            fail(issue::kMetaTau, Severity::Error, o + 4, "tau = " + num(ch.tau) + ", must be <= 65535 and <= m1*m2*nL*nV");
        ch.epsilon = f32(p + o + 8);
        if (!(std::isfinite(ch.epsilon) && ch.epsilon >= 0)) fail(issue::kMetaEpsilon, Severity::Error, o + 8, "epsilon must be finite and >= 0");
    }
    uint64_t o = kMetaFixedBytes + uint64_t(kMetaChannelBytes) * C;
    bool dir_bad = false;
    for (int table = 0; table < 2; ++table) {
        std::vector<Direction>& dirs = table ? m.views : m.lights;
        dirs.resize(table ? nV : nL);
        for (auto& d : dirs) {
            d.theta = f32(p + o);
            d.phi = f32(p + o + 4);
            const bool ok = std::isfinite(d.theta) && d.theta >= 0 && d.theta <= 1.5707964f && std::isfinite(d.phi) &&
                            std::fabs(d.phi) <= 6.2831854f;
            if (!ok && !dir_bad) {
                fail(issue::kMetaDirections, Severity::Error, o, std::string(table ? "view" : "light") +
                     " direction outside the hemisphere (theta in [0, pi/2], |phi| <= 2 pi)");
                dir_bad = true;
            }
            o += 8;
        }
    }
    m.writer.assign(reinterpret_cast<const char*>(p + o + 4), wl);
    m.settings.assign(reinterpret_cast<const char*>(p + o + 8 + wl), sl);
    if (!valid_utf8(m.writer) || !valid_utf8(m.settings))
        fail(issue::kMetaText, Severity::Warning, o, "writer or settings text is not valid UTF-8");
    tiling = Tiling{m.patches_x(), m.patches_y(), tx, ty};
    for (auto& ch : m.channels) {
        ch.ensemble.K = m.K;
        ch.ensemble.shape = m.shape();
    }
}

void Decoder::parse_norm() {
    const std::vector<size_t> norms = of_type(kNORM);
    if (!mat.pre.normalize) {
        if (!norms.empty())
            rep.add(issue::kNormPresence, Severity::Error, "NORM", int64_t(chunks[norms[0]].entry_offset),
                    "NORM chunk although META says the data are not normalised");
        return;
    }
    if (norms.size() != 1) {
        rep.add(issue::kNormPresence, Severity::Error, "NORM", norms.empty() ? -1 : int64_t(chunks[norms[1]].entry_offset),
                norms.empty() ? "META says normalised, but there is no NORM chunk" : num(norms.size()) + " NORM chunks, expected 1");
        if (norms.empty()) return;
    }
    const size_t i = norms[0];
    const uint64_t J = uint64_t(mat.lights.size()) * mat.views.size();
    std::vector<uint8_t> b;
    if (!load(i, 8 * J, issue::kNormSize, Severity::Error, "2 x nL x nV float32", b)) return;
    mat.pre.mean.resize(size_t(J));
    mat.pre.stddev.resize(size_t(J));
    bool reported = false;
    for (uint64_t j = 0; j < J; ++j) {
        mat.pre.mean[j] = f32(&b[4 * j]);
        mat.pre.stddev[j] = f32(&b[4 * (J + j)]);
        const bool mean_ok = std::isfinite(mat.pre.mean[j]);
        if (!reported && (!mean_ok || !(std::isfinite(mat.pre.stddev[j]) && mat.pre.stddev[j] > 0))) {
            const uint64_t pos = mean_ok ? 4 * (J + j) : 4 * j;
            rep.add(issue::kNormValues, Severity::Error, label(i), at(i, pos),
                    (mean_ok ? "stddev[" + num(j) + "] = " + json::num(mat.pre.stddev[j]) + ", must be finite and > 0"
                             : "mean[" + num(j) + "] is not finite") + where(i, pos));
            reported = true;
        }
    }
}

void Decoder::parse_dicts(size_t C, uint32_t K, const Shape& s, std::vector<Ensemble*> into) {
    std::vector<std::vector<size_t>> per(C);
    for (size_t i : of_type(kDICT)) {
        if (chunks[i].channel >= C)
            rep.add(issue::kChunkTarget, Severity::Error, label(i), int64_t(chunks[i].entry_offset + entry::channel),
                    "DICT for channel " + num(chunks[i].channel) + ", the file has " + num(C));
        else
            per[chunks[i].channel].push_back(i);
    }
    dict_raw.assign(C, {});
    const uint64_t elements = uint64_t(K) * (uint64_t(s.m1) * s.m1 + uint64_t(s.m2) * s.m2 + uint64_t(s.nL) * s.nL + uint64_t(s.nV) * s.nV);
    for (size_t c = 0; c < C; ++c) {
        const std::string name = hdr.kind == kKindMaterial ? std::string(1, mat.channels[c].name) : std::string(1, ens.channels[c].name);
        if (per[c].size() != 1) {
            rep.add(issue::kDictPresence, Severity::Error, "DICT[" + name + "]", per[c].empty() ? -1 : int64_t(chunks[per[c][1]].entry_offset),
                    per[c].empty() ? "no dictionary chunk for channel " + name : num(per[c].size()) + " dictionary chunks for channel " + name);
            if (per[c].empty()) continue;
        }
        const size_t i = per[c][0];
        std::vector<uint8_t>& b = dict_raw[c];
        if (!load(i, 2 * elements, issue::kDictSize, Severity::Error, "fp16 x K x (m1^2 + m2^2 + nL^2 + nV^2)", b)) continue;
        Ensemble& e = *into[c];
        e.K = K;
        e.shape = s;
        uint64_t pos = 0;
        bool reported = false;
        for (int j = 0; j < 4; ++j) {
            const uint64_t n = uint64_t(K) * s.dim(j) * s.dim(j);
            e.mode[j].resize(size_t(n));
            for (uint64_t k = 0; k < n; ++k, pos += 2) {
                const uint16_t h = u16(&b[pos]);
                if ((h & 0x7c00) == 0x7c00 && !reported) {
                    rep.add(issue::kDictValues, Severity::Error, label(i), at(i, pos), "dictionary element is Inf or NaN" + where(i, pos));
                    reported = true;
                }
                e.mode[j][k] = half_to_float(h);
            }
        }
    }
}

void Decoder::parse_ensr() {
    if (!of_type(kDICT).empty())
        rep.add(issue::kEnsrPresence, Severity::Error, "DICT", int64_t(chunks[of_type(kDICT)[0]].entry_offset),
                "DICT chunk in a material whose META says the ensemble is external");
    const std::vector<size_t> refs = of_type(kENSR);
    if (refs.size() != 1) {
        rep.add(issue::kEnsrPresence, Severity::Error, "ENSR", refs.empty() ? -1 : int64_t(chunks[refs[1]].entry_offset),
                refs.empty() ? "META says the ensemble is external, but there is no ENSR chunk" : num(refs.size()) + " ENSR chunks, expected 1");
        if (refs.empty()) return;
    }
    const size_t i = refs[0];
    ensr_chunk = i;
    const uint64_t n = chunks[i].uncompressed_bytes;
    if (n < kHashBytes + 4 || n > kHashBytes + 4 + kEnsrMaxNameBytes) {
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", int64_t(chunks[i].entry_offset + entry::uncompressed_bytes),
                "ENSR is " + num(n) + " bytes, expected 36 to 291");
        return;
    }
    std::vector<uint8_t> b;
    if (!load(i, n, issue::kEnsrMalformed, Severity::Error, "", b)) return;
    std::memcpy(ens_hash.data(), b.data(), kHashBytes);
    const uint32_t len = u32(&b[kHashBytes]);
    if (uint64_t(len) + kHashBytes + 4 != n) {
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", at(i, kHashBytes), "file name length " + num(len) + " does not match the chunk size" + where(i, kHashBytes));
        return;
    }
    ens_name.assign(reinterpret_cast<const char*>(&b[kHashBytes + 4]), len);
    if (ens_name.empty() || ens_name.find_first_of(std::string("/\\\0", 3)) != std::string::npos || ens_name == "." || ens_name == ".." ||
        !valid_utf8(ens_name))
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", at(i, kHashBytes + 4),
                "file name must be a non-empty UTF-8 name without path separators" + where(i, kHashBytes + 4));
}

void Decoder::build_stream_table() {
    const uint64_t C = mat.channels.size(), T = tiling.count();
    // Bounded by the index size before the table is allocated: every slot needs a chunk.
    if (C * T * 4 > chunks.size()) {
        rep.add(issue::kStreamPresence, Severity::Error, "index", header::chunk_count,
                num(T) + " tiles x " + num(C) + " channels need " + num(C * T * 4) + " stream chunks, the index has " + num(chunks.size()) + " entries");
        streams_ok = false;
        return;
    }
    stream_slot.assign(size_t(C * T * 4), -1);
    bool old_minor_reported = false;
    for (size_t i = 0; i < chunks.size(); ++i) {
        const ChunkInfo& c = chunks[i];
        if (!stream_type(c.type) || !usable[i]) continue;
        // Spec 4 and 6.8: the layered encoding came with 1.1, so a 1.0 file cannot use it.
        if ((c.type == kLAYL || c.type == kLAYV) && hdr.minor < kVersionMinorLayered && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, label(i), int64_t(c.entry_offset),
                    fourcc_name(c.type) + " (layered stream encoding, v1.1) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        if (c.channel >= C || c.tile >= T) {
            rep.add(issue::kChunkTarget, Severity::Error, label(i), int64_t(c.entry_offset + (c.channel >= C ? entry::channel : entry::tile)),
                    "stream chunk for channel " + num(c.channel) + " tile " + num(c.tile) + ", the file has " + num(C) + " channels and " + num(T) + " tiles");
            usable[i] = false;
            continue;
        }
        int64_t& slot = stream_slot[size_t((c.channel * T + c.tile) * 4 + stream_of(c.type))];
        if (slot >= 0) {
            rep.add(issue::kStreamPresence, Severity::Error, label(i), int64_t(c.entry_offset), "repeated stream chunk " + label(i));
            continue;
        }
        slot = int64_t(i);
    }
    size_t missing = 0;
    for (uint64_t k = 0; k < stream_slot.size(); ++k) {
        if (stream_slot[k] >= 0) continue;
        if (++missing <= 8) {
            const uint64_t c = k / 4 / T, t = (k / 4) % T;
            rep.add(issue::kStreamPresence, Severity::Error,
                    fourcc_name(kStreamTypes[k % 4]) + "[" + mat.channels[c].name + "] tile " + num(t), -1,
                    "missing stream chunk " + fourcc_name(kStreamTypes[k % 4]) + " of channel " + mat.channels[c].name + ", tile " + num(t));
        }
    }
    if (missing > 8)
        rep.add(issue::kStreamPresence, Severity::Error, "index", -1, num(missing - 8) + " more stream chunks missing");
}

void Decoder::parse_emet() {
    const std::vector<size_t> metas = of_type(kEMET);
    if (metas.size() != 1)
        rep.add(issue::kMetaCount, Severity::Fatal, "EMET", -1, metas.empty() ? "no EMET chunk" : num(metas.size()) + " EMET chunks, expected 1");
    const size_t mi = metas[0];
    const ChunkInfo& mc = chunks[mi];
    if (mc.uncompressed_bytes < kEmetFixedBytes || mc.uncompressed_bytes > kEmetFixedBytes + kMaxChannels * kEmetChannelBytes)
        rep.add(issue::kMetaSize, Severity::Fatal, "EMET", int64_t(mc.entry_offset + entry::uncompressed_bytes),
                "EMET is " + num(mc.uncompressed_bytes) + " bytes, expected 48, 64 or 80");
    if (!load(mi, mc.uncompressed_bytes, issue::kMetaSize, Severity::Fatal, "", emet_raw)) throw Stop{};
    const uint8_t* p = emet_raw.data();
    auto fail = [&](int id, Severity s, uint64_t pos, const std::string& msg) { rep.add(id, s, "EMET", at(mi, pos), msg + where(mi, pos)); };
    Shape s{u32(p), u32(p + 4), u32(p + 8), u32(p + 12)};
    const uint32_t K = u32(p + 16), C = u32(p + 20);
    const char* names[] = {"m1", "m2", "nL", "nV", "K"};
    for (uint32_t f = 0; f < 5; ++f)
        if (u32(p + 4 * f) == 0) fail(issue::kMetaDimensions, Severity::Fatal, 4 * f, std::string(names[f]) + " is 0");
    if (s.size() >= kMaxShapeSize) fail(issue::kMetaDimensions, Severity::Fatal, 0, "m1*m2*nL*nV = " + num(s.size()) + ", must be < 2^24");
    if (K > kMaxK) fail(issue::kMetaDimensions, Severity::Fatal, 16, "K = " + num(K) + ", at most 256");
    if (C == 0 || C > kMaxChannels) fail(issue::kMetaChannels, Severity::Fatal, 20, num(C) + " channels, expected 1 to 3");
    if (emet_raw.size() != kEmetFixedBytes + uint64_t(kEmetChannelBytes) * C)
        fail(issue::kMetaSize, Severity::Fatal, 20, "EMET is " + num(emet_raw.size()) + " bytes, " + num(C) + " channels need " + num(kEmetFixedBytes + uint64_t(kEmetChannelBytes) * C));
    if (!newer_minor && (u32(p + 24) || u32(p + 28))) fail(issue::kMetaReserved, Severity::Error, 24, "reserved EMET fields are not 0");
    ens.channels.resize(C);
    for (uint32_t c = 0; c < C; ++c) {
        const uint64_t o = kEmetFixedBytes + uint64_t(kEmetChannelBytes) * c;
        EnsembleChannel& ch = ens.channels[c];
        ch.name = char(p[o]);
        if (!valid_name(p[o])) fail(issue::kMetaChannels, Severity::Fatal, o, "channel " + num(c) + " name is not Y, U, V, R, G or B");
        for (uint32_t d = 0; d < c; ++d)
            if (ens.channels[d].name == ch.name) fail(issue::kMetaChannels, Severity::Fatal, o, std::string("channel ") + ch.name + " appears twice");
        if (!newer_minor && (p[o + 1] || p[o + 2] || p[o + 3] || u32(p + o + 12)))
            fail(issue::kMetaReserved, Severity::Error, o + 1, "reserved channel fields are not 0");
        ch.tau = u32(p + o + 4);
        if (ch.tau > kMaxTau || ch.tau > s.size()) fail(issue::kMetaTau, Severity::Error, o + 4, "tau = " + num(ch.tau) + ", must be <= 65535 and <= m1*m2*nL*nV");
        ch.epsilon = f32(p + o + 8);
        if (!(std::isfinite(ch.epsilon) && ch.epsilon >= 0)) fail(issue::kMetaEpsilon, Severity::Error, o + 8, "epsilon must be finite and >= 0");
        ch.ensemble.K = K;
        ch.ensemble.shape = s;
    }
}

void Decoder::parse_trai() {
    const std::vector<size_t> t = of_type(ktrai);
    if (t.empty()) return;
    std::vector<uint8_t> b;
    if (!load(t[0], chunks[t[0]].uncompressed_bytes, issue::kDecompression, Severity::Error, "", b)) return;
    ens.training_json.assign(b.begin(), b.end());
    if (!valid_utf8(ens.training_json))
        rep.add(issue::kMetaText, Severity::Warning, label(t[0]), int64_t(chunks[t[0]].offset), "training metadata is not valid UTF-8");
}

bool Decoder::tile(size_t c, uint32_t t, TileData& out) {
    out = TileData{};
    out.tile = t;
    if (!streams_ok || c >= mat.channels.size() || t >= tiling.count()) return false;
    const SparseChannel& ch = mat.channels[c];
    const int64_t* slot = &stream_slot[size_t((c * tiling.count() + t) * 4)];
    for (int s = 0; s < 4; ++s)
        if (slot[s] < 0) return false;  // reported by build_stream_table
    const uint64_t n = tiling.patch_count(t);
    std::vector<uint8_t> b;
    const size_t mi = size_t(slot[kStreamMemb]), ci = size_t(slot[kStreamCnts]), li = size_t(slot[kStreamLocs]), vi = size_t(slot[kStreamVals]);
    if (!load(mi, n, issue::kStreamPatchSize, Severity::Error, "1 byte x " + num(n) + " patches", b)) return false;
    out.patches = tiling.patches(t);  // n entries: no larger than the MEMB payload just read
    out.membership = b;
    for (uint64_t k = 0; k < n; ++k)
        if (out.membership[k] >= mat.K) {
            rep.add(issue::kMembership, Severity::Error, label(mi), at(mi, k),
                    "membership " + num(out.membership[k]) + " of patch " + num(out.patches[k]) + " is not < K = " + num(mat.K) + where(mi, k));
            break;
        }
    if (!load(ci, 2 * n, issue::kStreamPatchSize, Severity::Error, "2 bytes x " + num(n) + " patches", b)) return false;
    out.counts.resize(size_t(n));
    uint64_t total = 0;
    bool reported = false;
    for (uint64_t k = 0; k < n; ++k) {
        out.counts[k] = u16(&b[2 * k]);
        total += out.counts[k];
        if (out.counts[k] > ch.tau && !reported) {
            rep.add(issue::kCount, Severity::Error, label(ci), at(ci, 2 * k),
                    "count " + num(out.counts[k]) + " of patch " + num(out.patches[k]) + " exceeds tau = " + num(ch.tau) + where(ci, 2 * k));
            reported = true;
        }
    }
    // Spec 6.8: LAYL goes with LAYV and LOCS with VALS, since the layered order pairs them.
    const bool lay = chunks[li].type == kLAYL;
    if (lay != (chunks[vi].type == kLAYV)) {
        rep.add(issue::kLayeredMixed, Severity::Error, label(vi), int64_t(chunks[vi].entry_offset),
                label(li) + " and " + label(vi) + " use different stream encodings (LAYL pairs with LAYV, LOCS with VALS)");
        return false;
    }
    if (!load(li, 3 * total, issue::kCoefficientSize, Severity::Error, "3 bytes x " + num(total) + " coefficients", b)) return false;
    std::vector<uint8_t> vb;
    if (!load(vi, 2 * total, issue::kCoefficientSize, Severity::Error, "2 bytes x " + num(total) + " coefficients", vb)) return false;
    out.locations.resize(size_t(total));
    out.values.resize(size_t(total));
    // Byte offset (low byte) of the q-th coefficient in its payloads, for messages.
    std::vector<uint32_t> stored;
    const uint64_t size = mat.shape().size();
    bool bad_range = false, bad_dup = false, bad_order = false, bad_value = false;
    auto lpos = [&](uint64_t q) { return lay ? uint64_t(stored[q]) : 3 * q; };
    auto vpos = [&](uint64_t q) { return lay ? uint64_t(stored[q]) : 2 * q; };
    if (!lay) {
        for (uint64_t k = 0; k < total; ++k) out.locations[k] = bytes::u24(&b[3 * k]);
        for (uint64_t k = 0; k < total; ++k) out.values[k] = u16(&vb[2 * k]);
    } else {
        // Planes: byte j of element i at j N + i. Per patch and layer, deltas accumulate from 0;
        // after the first of a layer a delta of 0 would repeat a location (8011). A sum past the
        // data-point size (8006) is reported at the first delta that reaches it.
        std::vector<uint32_t> loc(static_cast<size_t>(total));
        std::vector<uint16_t> val(static_cast<size_t>(total));
        stored.resize(size_t(total));
        bool bad_layer = false;
        uint64_t start = 0;
        for (uint64_t k = 0; k < n; ++k) {
            const uint64_t cnt = out.counts[k];
            for (uint64_t s = 0; s < cnt; s = layered::next_boundary(s)) {
                const uint64_t e = std::min<uint64_t>(layered::next_boundary(s), cnt);
                uint64_t prev = 0;
                for (uint64_t q = start + s; q < start + e; ++q) {
                    const uint64_t d = uint64_t(b[q]) | uint64_t(b[total + q]) << 8 | uint64_t(b[2 * total + q]) << 16;
                    if (q > start + s && d == 0 && !bad_layer) {
                        rep.add(issue::kLayeredOrder, Severity::Error, label(li), at(li, q),
                                "location delta 0 in layer [" + num(s) + ", " + num(e) + ") of patch " + num(out.patches[k]) +
                                    ": locations must increase within a layer" + where(li, q));
                        bad_layer = true;
                    }
                    prev += d;  // < 2^40: at most 65535 deltas below 2^24
                    if (prev >= size && !bad_range) {
                        rep.add(issue::kLocationRange, Severity::Error, label(li), at(li, q),
                                "location " + num(prev) + " (sum of the deltas of layer [" + num(s) + ", " + num(e) + ") of patch " +
                                    num(out.patches[k]) + ") is not < m1*m2*nL*nV = " + num(size) + where(li, q));
                        bad_range = true;
                    }
                    loc[q] = uint32_t(std::min<uint64_t>(prev, 0xFFFFFFFFu));
                    val[q] = uint16_t(vb[q] | vb[total + q] << 8);
                    stored[q] = uint32_t(q);
                }
                // Back to the canonical magnitude order within the layer (spec 6.8).
                std::sort(stored.begin() + long(start + s), stored.begin() + long(start + e), [&](uint32_t x, uint32_t y) {
                    return layered::canonical_before(val[x], loc[x], val[y], loc[y]);
                });
            }
            start += cnt;
        }
        for (uint64_t q = 0; q < total; ++q) {
            out.locations[q] = loc[stored[q]];
            out.values[q] = val[stored[q]];
        }
    }
    std::vector<uint32_t> sorted;
    uint64_t first = 0;
    for (uint64_t k = 0; k < n; ++k) {
        const uint64_t end = first + out.counts[k];
        for (uint64_t q = first; q < end; ++q) {
            if (out.locations[q] >= size && !bad_range) {
                rep.add(issue::kLocationRange, Severity::Error, label(li), at(li, lpos(q)),
                        "location " + num(out.locations[q]) + " of patch " + num(out.patches[k]) + " is not < m1*m2*nL*nV = " + num(size) + where(li, lpos(q)));
                bad_range = true;
            }
            const uint16_t v = out.values[q];
            if ((v & 0x7c00) == 0x7c00 && !bad_value) {
                rep.add(issue::kValueFinite, Severity::Error, label(vi), at(vi, vpos(q)), "coefficient value is Inf or NaN" + where(vi, vpos(q)));
                bad_value = true;
            }
            if (q > first && (v & 0x7fff) > (out.values[q - 1] & 0x7fff) && !bad_order) {
                rep.add(issue::kValueOrder, Severity::Error, label(vi), at(vi, vpos(q)),
                        "coefficients of patch " + num(out.patches[k]) + " are not ordered by decreasing |value|" + where(vi, vpos(q)));
                bad_order = true;
            }
        }
        if (!bad_dup) {
            sorted.assign(out.locations.begin() + first, out.locations.begin() + end);
            std::sort(sorted.begin(), sorted.end());
            const auto d = std::adjacent_find(sorted.begin(), sorted.end());
            if (d != sorted.end()) {
                uint64_t q = first;
                while (out.locations[q] != *d) ++q;
                rep.add(issue::kLocationDuplicate, Severity::Error, label(li), at(li, lpos(q)),
                        "location " + num(*d) + " appears twice in patch " + num(out.patches[k]) + where(li, lpos(q)));
                bad_dup = true;
            }
        }
        first = end;
    }
    return true;
}

void Decoder::check_all_tiles() {
    if (!streams_ok || stream_slot.empty()) return;
    TileData t;
    for (size_t c = 0; c < mat.channels.size(); ++c)
        for (uint32_t k = 0; k < tiling.count(); ++k) tile(c, k, t);
}

void Decoder::check_orthonormality() {
    auto check = [&](const Ensemble& e, char name) {
        for (int j = 0; j < 4; ++j) {
            const uint32_t n = e.shape.dim(j);
            if (e.mode[j].size() != uint64_t(e.K) * n * n) return;
            for (uint32_t k = 0; k < e.K; ++k) {
                const float* U = &e.mode[j][size_t(k) * n * n];
                double worst = 0;
                for (uint32_t a = 0; a < n; ++a)
                    for (uint32_t b = a; b < n; ++b) {
                        double s = 0;
                        for (uint32_t r = 0; r < n; ++r) s += double(U[a * n + r]) * U[b * n + r];
                        worst = std::max(worst, std::fabs(s - (a == b ? 1.0 : 0.0)));
                    }
                if (worst > 1e-2) {
                    char buf[160];
                    std::snprintf(buf, sizeof buf, "dictionary %u mode %d of channel %c is not orthonormal (max |U^T U - I| = %.3g > 0.01)",
                                  k, j + 1, name, worst);
                    rep.add(issue::kDictOrthonormal, Severity::Warning, std::string("DICT[") + name + "]", -1, buf);
                    return;
                }
            }
        }
    };
    if (hdr.kind == kKindMaterial) {
        if (!external)
            for (const auto& ch : mat.channels) check(ch.ensemble, ch.name);
    } else {
        for (const auto& ch : ens.channels) check(ch.ensemble, ch.name);
    }
}

Material Decoder::read_all() {
    if (hdr.kind != kKindMaterial) throw std::logic_error("btfz: read_all on an ensemble file");
    if (external && !attached)
        rep.add(issue::kEnsembleNotFound, Severity::Error, "ENSR", int64_t(chunks.empty() ? 0 : chunks[ensr_chunk].offset),
                "external ensemble " + hash_hex(ens_hash) + " (" + ens_name + ") was not found");
    Material m = mat;
    load_extras(m.extra_chunks);
    const uint32_t P = m.patch_count();
    const uint32_t T = uint32_t(tiling.count());
    for (size_t c = 0; c < m.channels.size(); ++c) {
        SparseChannel& ch = m.channels[c];
        std::vector<TileData> tiles(T);
        for (uint32_t t = 0; t < T; ++t)
            if (!tile(c, t, tiles[t])) throw FormatError(ErrorKind::Corrupt, issue::kStreamPresence, "tile " + num(t), 0, "tile could not be read");
        // Allocated only now that every tile's MEMB chunk (P bytes in all) has been read.
        ch.membership.assign(P, 0);
        ch.counts.assign(P, 0);
        uint64_t total = 0;
        for (uint32_t t = 0; t < T; ++t) {
            for (size_t k = 0; k < tiles[t].patches.size(); ++k) {
                ch.membership[tiles[t].patches[k]] = tiles[t].membership[k];
                ch.counts[tiles[t].patches[k]] = tiles[t].counts[k];
            }
            total += tiles[t].locations.size();
        }
        std::vector<uint64_t> first(P + 1, 0);
        for (uint32_t p = 0; p < P; ++p) first[p + 1] = first[p] + ch.counts[p];
        ch.locations.resize(size_t(total));
        ch.values.resize(size_t(total));
        for (uint32_t t = 0; t < T; ++t) {
            const TileData& d = tiles[t];
            uint64_t q = 0;
            for (size_t k = 0; k < d.patches.size(); ++k) {
                const uint64_t dst = first[d.patches[k]];
                for (uint32_t i = 0; i < d.counts[k]; ++i, ++q) {
                    ch.locations[size_t(dst + i)] = d.locations[size_t(q)];
                    ch.values[size_t(dst + i)] = d.values[size_t(q)];
                }
            }
            tiles[t] = TileData{};
        }
    }
    return m;
}

void Decoder::load_extras(std::vector<ExtraChunk>& out) {
    out.clear();
    if (hdr.kind != kKindMaterial) return;
    std::vector<size_t> list = extras;
    for (size_t i : of_type(ktrai)) list.push_back(i);
    std::sort(list.begin(), list.end());
    for (size_t i : list) {
        ExtraChunk e;
        if (!usable[i] || !load(i, chunks[i].uncompressed_bytes, issue::kDecompression, Severity::Error, "", e.payload)) continue;
        for (int k = 0; k < 4; ++k) e.type[size_t(k)] = char((chunks[i].type >> (8 * k)) & 0xFF);
        e.channel = chunks[i].channel;
        e.tile = chunks[i].tile;
        out.push_back(std::move(e));
    }
}

std::vector<uint8_t> Decoder::chunk(size_t i) {
    std::vector<uint8_t> b;
    if (i >= chunks.size()) throw std::out_of_range("btfz: chunk index");
    if (!usable[i]) throw FormatError(ErrorKind::Corrupt, issue::kChunkBounds, label(i), chunks[i].entry_offset, "chunk cannot be read");
    load(i, chunks[i].uncompressed_bytes, issue::kDecompression, Severity::Error, "", b);
    return b;
}

void Decoder::attach(const EnsembleSet& e, const Hash256& hash) {
    if (!external) throw std::logic_error("btfz: attach_ensemble on a material with an embedded ensemble");
    const int64_t off = int64_t(chunks[ensr_chunk].offset);
    if (hash != ens_hash)
        rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off, "ensemble hash " + hash_hex(hash) + " is not the referenced " + hash_hex(ens_hash));
    for (auto& ch : mat.channels) {
        const EnsembleChannel* f = nullptr;
        for (const auto& ec : e.channels)
            if (ec.name == ch.name) f = &ec;
        if (!f) {
            rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off, std::string("referenced ensemble has no channel ") + ch.name);
            continue;
        }
        if (f->ensemble.K != mat.K || f->ensemble.shape != mat.shape()) {
            rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off,
                    std::string("referenced ensemble channel ") + ch.name + " has another K or m1 x m2 x nL x nV than META");
            continue;
        }
        ch.ensemble = f->ensemble;
    }
    attached = true;
}

Hash256 Decoder::ensemble_hash() const {
    Sha256 h;
    h.update(emet_raw.data(), emet_raw.size());
    for (const auto& d : dict_raw) h.update(d.data(), d.size());
    return h.finish();
}

}  // namespace btfz
