// The checking reader: the chunk index (spec section 5): entry fields, chunk kinds and targets,
// bounds, alignment, overlaps and the reader limits (5.7).
#include "decoder_internal.hpp"

#include <algorithm>

#include "crc32c.hpp"

namespace btfz {
using namespace decoding;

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
    bool old_minor_reported = false;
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
        // Spec 4, 6.9: DICJ came with 1.2. Reported here, before META, whose channel joint_rank a
        // file of minor version 0 or 1 cannot have (there it is reserved: 5006 follows).
        if (c.type == kDICJ && hdr.minor < kVersionMinorJoint && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, lab, eo,
                    "DICJ (joint angular dictionaries, v1.2) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        if (c.type == kCHRM && hdr.minor < kVersionMinorChroma && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, lab, eo,
                    "CHRM (ratio-chroma working space, v1.3) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        if (c.type == kNRMH && hdr.minor < kVersionMinorNormHalf && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, lab, eo,
                    "NRMH (f16 normalisation table, v1.4) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        const bool whole_file = c.type == kMETA || c.type == kNORM || c.type == kNRMH || c.type == kENSR || c.type == kEMET || c.type == ktrai ||
                                c.type == kCHRM;
        const bool bad_target = whole_file ? (c.channel != kNoChannel || c.tile != kNoTile)
                                           : dict_type(c.type) ? (c.tile != kNoTile || c.channel == kNoChannel)
                                                             : (c.channel == kNoChannel || c.tile == kNoTile);
        if (bad_target) {
            rep.add(issue::kChunkTarget, Severity::Error, lab, eo + entry::channel,
                    fourcc_name(c.type) + (whole_file ? " must have channel 255 and tile 0xFFFFFFFF"
                                           : dict_type(c.type) ? " must name a channel and have tile 0xFFFFFFFF"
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

}  // namespace btfz
