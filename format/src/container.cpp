// Assembling chunk payloads into a .btfz byte image: compression choice, alignment, checksums.
#include "btfz/container.hpp"

#include <zstd.h>

#include <cstring>
#include <stdexcept>

#include "bytes.hpp"
#include "crc32c.hpp"

namespace btfz {
namespace {
uint64_t align_up(uint64_t x) { return (x + layout::kAlignment - 1) / layout::kAlignment * layout::kAlignment; }

void seal_header(std::vector<uint8_t>& f) {
    using namespace layout;
    const uint32_t n = bytes::u32(&f[header::chunk_count]);
    const uint64_t io = bytes::u64(&f[header::index_offset]);
    if (io <= f.size() && uint64_t(n) * kEntryBytes <= f.size() - io)
        bytes::set_u32(&f[header::index_checksum], crc32c(&f[io], size_t(n) * kEntryBytes));
    bytes::set_u32(&f[header::header_checksum], crc32c(f.data(), header::header_checksum));
}
}  // namespace

std::vector<uint8_t> assemble(const std::vector<RawChunk>& chunks, const AssembleOptions& opt) {
    using namespace layout;
    struct Stored {
        std::vector<uint8_t> zbytes;  // empty: stored raw
        bool z = false;
    };
    std::vector<Stored> stored(chunks.size());
    for (size_t i = 0; i < chunks.size(); ++i) {
        const auto& c = chunks[i];
        if (!opt.compress || !c.may_compress || c.payload.size() < 64) continue;
        std::vector<uint8_t> z(ZSTD_compressBound(c.payload.size()));
        const size_t n = ZSTD_compress(z.data(), z.size(), c.payload.data(), c.payload.size(), opt.zstd_level);
        if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
        if (n >= c.payload.size()) continue;  // zstd did not help: store raw
        z.resize(n);
        stored[i].zbytes = std::move(z);
        stored[i].z = true;
    }
    const uint64_t index_offset = kHeaderBytes;
    uint64_t pos = align_up(index_offset + uint64_t(chunks.size()) * kEntryBytes);
    std::vector<uint64_t> offsets(chunks.size());
    uint64_t end = index_offset + uint64_t(chunks.size()) * kEntryBytes;
    for (size_t i = 0; i < chunks.size(); ++i) {
        const uint64_t n = stored[i].z ? stored[i].zbytes.size() : chunks[i].payload.size();
        offsets[i] = pos;
        end = pos + n;
        pos = align_up(end);
    }
    std::vector<uint8_t> f(size_t(end), 0);
    std::memcpy(&f[header::identifier], kIdentifier, sizeof kIdentifier);
    bytes::set_u16(&f[header::version_major], kVersionMajor);
    bytes::set_u16(&f[header::version_minor], opt.minor);
    bytes::set_u32(&f[header::kind], opt.kind);
    bytes::set_u64(&f[header::file_bytes], end);
    bytes::set_u64(&f[header::index_offset], index_offset);
    bytes::set_u32(&f[header::chunk_count], uint32_t(chunks.size()));
    for (size_t i = 0; i < chunks.size(); ++i) {
        const auto& c = chunks[i];
        const std::vector<uint8_t>& data = stored[i].z ? stored[i].zbytes : c.payload;
        uint8_t* e = &f[size_t(index_offset + i * kEntryBytes)];
        bytes::set_u32(e + entry::type, c.type);
        e[entry::channel] = c.channel;
        e[entry::compression] = stored[i].z ? kCompressionZstd : kCompressionNone;
        bytes::set_u32(e + entry::tile, c.tile);
        bytes::set_u32(e + entry::checksum, crc32c(data.data(), data.size()));
        bytes::set_u64(e + entry::offset, offsets[i]);
        bytes::set_u64(e + entry::stored_bytes, data.size());
        bytes::set_u64(e + entry::uncompressed_bytes, c.payload.size());
        if (!data.empty()) std::memcpy(&f[size_t(offsets[i])], data.data(), data.size());
    }
    seal_header(f);
    return f;
}

void reseal(std::vector<uint8_t>& f, bool chunk_checksums) {
    using namespace layout;
    if (f.size() < kHeaderBytes) return;
    const uint32_t n = bytes::u32(&f[header::chunk_count]);
    const uint64_t io = bytes::u64(&f[header::index_offset]);
    if (chunk_checksums && io <= f.size() && uint64_t(n) * kEntryBytes <= f.size() - io) {
        for (uint32_t i = 0; i < n; ++i) {
            uint8_t* e = &f[size_t(io + uint64_t(i) * kEntryBytes)];
            const uint64_t off = bytes::u64(e + entry::offset), len = bytes::u64(e + entry::stored_bytes);
            if (off <= f.size() && len <= f.size() - off)
                bytes::set_u32(e + entry::checksum, crc32c(f.data() + off, size_t(len)));
        }
    }
    seal_header(f);
}

}  // namespace btfz
