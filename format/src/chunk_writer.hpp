// Writes a .btfz byte image chunk by chunk (spec sections 2, 3, 5): the chunk count is fixed up
// front, so the index is reserved directly after the header and filled in by finish(), and each
// payload goes to the sink (zstd where smaller, CRC-32C, 64-byte alignment) as soon as it is added.
// Only the index entries stay in memory. assemble() and the streaming material writer both use it,
// so a file written in one piece and one written tile by tile are the same bytes.
#pragma once

#include <zstd.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <vector>

#include "btfz/container.hpp"

namespace btfz::detail {

// Where the bytes go: positional writes (the header and index are written last, at 0 and 64).
using SinkWrite = std::function<void(uint64_t offset, const uint8_t* data, size_t n)>;

class ChunkWriter {
public:
    ChunkWriter(SinkWrite sink, uint64_t chunk_count, const AssembleOptions& opt);
    ~ChunkWriter();
    ChunkWriter(const ChunkWriter&) = delete;
    ChunkWriter& operator=(const ChunkWriter&) = delete;

    void add(const RawChunk& c);  // the next chunk, in file order
    // The next chunks, in file order: the same bytes as add() for each, compressed on several
    // threads when the payloads are large.
    void add_all(const std::vector<RawChunk>& chunks);
    // The next chunk, compressed (compress_payload) and checksummed (CRC-32C of the stored bytes) already.
    void add_stored(uint32_t type, uint8_t channel, uint32_t tile, bool zstd, uint32_t crc, uint64_t uncompressed,
                    const uint8_t* data, size_t n);
    void finish();                // after chunk_count chunks: index, then header
    uint64_t added() const { return entries_.size() / layout::kEntryBytes; }
    uint64_t chunk_count() const { return count_; }
    uint64_t end() const { return end_; }  // bytes written so far (the file size after finish)

private:
    SinkWrite sink_;
    uint64_t count_;
    AssembleOptions opt_;
    ZSTD_CCtx* zctx_ = nullptr;
    std::vector<uint8_t> entries_, zbuf_;
    uint64_t end_ = 0;
};

// The assembler's compression rule (spec 5.3): zstd at opt.zstd_level when allowed, the payload has
// at least 64 bytes and the frame is smaller; then true with the frame in `out`. `ctx` is created on
// first use (the caller frees it); one context per thread.
bool compress_payload(ZSTD_CCtx*& ctx, const RawChunk& c, const AssembleOptions& opt, std::vector<uint8_t>& out);

// A sink that appends to (and writes inside) a byte vector.
inline SinkWrite memory_sink(std::vector<uint8_t>& out) {
    return [&out](uint64_t offset, const uint8_t* data, size_t n) {
        if (offset + n > out.size()) out.resize(size_t(offset + n), 0);
        if (n) std::copy(data, data + n, out.begin() + long(offset));
    };
}

}  // namespace btfz::detail
