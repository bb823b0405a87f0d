// The checking reader: the 64-byte header (spec sections 2.1, 3, 4).
#include "decoder_internal.hpp"

#include <algorithm>
#include <cstring>

#include "crc32c.hpp"

namespace btfz {
using namespace decoding;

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

}  // namespace btfz
