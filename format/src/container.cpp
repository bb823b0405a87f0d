// Assembling chunk payloads into a .btfz byte image: compression choice, alignment, checksums.
#include "btfz/container.hpp"

#include <zstd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <thread>

#include "bytes.hpp"
#include "chunk_writer.hpp"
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

namespace detail {

ChunkWriter::ChunkWriter(SinkWrite sink, uint64_t chunk_count, const AssembleOptions& opt)
    : sink_(std::move(sink)), count_(chunk_count), opt_(opt) {
    using namespace layout;
    if (chunk_count > 0xFFFFFFFFu) throw std::invalid_argument("btfz writer: more than 2^32 - 1 chunks");
    entries_.reserve(size_t(chunk_count) * kEntryBytes);
    // Header and index are written by finish(); until then zeros hold their place.
    end_ = kHeaderBytes + chunk_count * kEntryBytes;
    const std::vector<uint8_t> zeros(size_t(std::min<uint64_t>(end_, 1u << 16)), 0);
    for (uint64_t at = 0; at < end_; at += zeros.size()) sink_(at, zeros.data(), size_t(std::min<uint64_t>(zeros.size(), end_ - at)));
}

ChunkWriter::~ChunkWriter() { ZSTD_freeCCtx(zctx_); }

bool compress_payload(ZSTD_CCtx*& ctx, const RawChunk& c, const AssembleOptions& opt, std::vector<uint8_t>& out) {
    if (!opt.compress || !c.may_compress || c.payload.size() < 64) return false;
    if (!ctx && !(ctx = ZSTD_createCCtx())) throw std::runtime_error("zstd: cannot create a compression context");
    out.resize(ZSTD_compressBound(c.payload.size()));
    const size_t k = ZSTD_compressCCtx(ctx, out.data(), out.size(), c.payload.data(), c.payload.size(), opt.zstd_level);
    if (ZSTD_isError(k)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(k));
    if (k >= c.payload.size()) return false;  // zstd did not help: store raw
    out.resize(k);
    return true;
}

void ChunkWriter::add(const RawChunk& c) {
    const bool z = compress_payload(zctx_, c, opt_, zbuf_);
    const uint8_t* data = z ? zbuf_.data() : c.payload.data();
    const size_t n = z ? zbuf_.size() : c.payload.size();
    add_stored(c.type, c.channel, c.tile, z, crc32c(data, n), c.payload.size(), data, n);
}

void ChunkWriter::add_all(const std::vector<RawChunk>& chunks) {
    // Chunks are compressed independently (one zstd frame each), so several threads may compress
    // them: the bytes are those of one thread. Worth it from a few MB of payloads (a 400 x 400
    // material's streams at zstd level 19: about 20 s on one core), not for small files.
    uint64_t payload = 0;
    for (const RawChunk& c : chunks) payload += c.payload.size();
    const unsigned threads = std::min<unsigned>(std::max(1u, std::thread::hardware_concurrency()), 8u);
    if (!opt_.compress || threads < 2 || payload < (4u << 20) || chunks.size() < 2) {
        for (const RawChunk& c : chunks) add(c);
        return;
    }
    std::vector<std::vector<uint8_t>> frames(chunks.size());
    std::vector<char> zstd(chunks.size(), 0);
    std::atomic<size_t> next{0};
    std::vector<std::exception_ptr> errors(threads);
    auto work = [&](unsigned t) {
        ZSTD_CCtx* ctx = nullptr;
        try {
            for (size_t i; (i = next.fetch_add(1)) < chunks.size();)
                zstd[i] = compress_payload(ctx, chunks[i], opt_, frames[i]);
        } catch (...) {
            errors[t] = std::current_exception();
            next = chunks.size();
        }
        ZSTD_freeCCtx(ctx);
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (std::thread& t : pool) t.join();
    for (const std::exception_ptr& e : errors)
        if (e) std::rethrow_exception(e);
    for (size_t i = 0; i < chunks.size(); ++i) {
        const RawChunk& c = chunks[i];
        const uint8_t* data = zstd[i] ? frames[i].data() : c.payload.data();
        const size_t n = zstd[i] ? frames[i].size() : c.payload.size();
        add_stored(c.type, c.channel, c.tile, zstd[i] != 0, crc32c(data, n), c.payload.size(), data, n);
        std::vector<uint8_t>().swap(frames[i]);
    }
}

void ChunkWriter::add_stored(uint32_t type, uint8_t channel, uint32_t tile, bool zstd, uint32_t crc, uint64_t uncompressed,
                             const uint8_t* data, size_t n) {
    using namespace layout;
    if (added() >= count_) throw std::logic_error("btfz writer: more chunks than the " + std::to_string(count_) + " announced");
    const uint64_t pos = align_up(end_);
    static const uint8_t zeros[kAlignment] = {};
    if (pos > end_) sink_(end_, zeros, size_t(pos - end_));
    if (n) sink_(pos, data, n);
    end_ = pos + n;
    const size_t at = entries_.size();
    entries_.resize(at + kEntryBytes, 0);
    uint8_t* e = &entries_[at];
    bytes::set_u32(e + entry::type, type);
    e[entry::channel] = channel;
    e[entry::compression] = zstd ? kCompressionZstd : kCompressionNone;
    bytes::set_u32(e + entry::tile, tile);
    bytes::set_u32(e + entry::checksum, crc);
    bytes::set_u64(e + entry::offset, pos);
    bytes::set_u64(e + entry::stored_bytes, n);
    bytes::set_u64(e + entry::uncompressed_bytes, uncompressed);
}

void ChunkWriter::finish() {
    using namespace layout;
    if (added() != count_)
        throw std::logic_error("btfz writer: " + std::to_string(added()) + " of " + std::to_string(count_) + " chunks written");
    if (!entries_.empty()) sink_(kHeaderBytes, entries_.data(), entries_.size());
    uint8_t h[kHeaderBytes] = {};
    std::memcpy(&h[header::identifier], kIdentifier, sizeof kIdentifier);
    bytes::set_u16(&h[header::version_major], kVersionMajor);
    bytes::set_u16(&h[header::version_minor], opt_.minor);
    bytes::set_u32(&h[header::kind], opt_.kind);
    bytes::set_u64(&h[header::file_bytes], end_);
    bytes::set_u64(&h[header::index_offset], kHeaderBytes);
    bytes::set_u32(&h[header::chunk_count], uint32_t(count_));
    bytes::set_u32(&h[header::index_checksum], crc32c(entries_.data(), entries_.size()));
    bytes::set_u32(&h[header::header_checksum], crc32c(h, header::header_checksum));
    sink_(0, h, sizeof h);
}

}  // namespace detail

std::vector<uint8_t> assemble(const std::vector<RawChunk>& chunks, const AssembleOptions& opt) {
    std::vector<uint8_t> f;
    detail::ChunkWriter w(detail::memory_sink(f), chunks.size(), opt);
    w.add_all(chunks);
    w.finish();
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
