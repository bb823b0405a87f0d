// The checking reader core: every rule of spec/btfz-v1.md, in the order a reader meets them.
// Sizes from the file are compared with what the metadata implies before anything is allocated.
// This part: findings, open() (the order of the parts), loading one chunk (bounds, checksum, zstd),
// the pass-through chunks. The other parts are listed in decoder_internal.hpp.
#include "decoder_internal.hpp"

#include <zstd.h>

#include <algorithm>

#include "crc32c.hpp"

namespace btfz {
using namespace decoding;

namespace {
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
        parse_chrm();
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

}  // namespace btfz
