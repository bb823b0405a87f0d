// MaterialStreamWriter: a material written tile by tile into a temporary file (or memory), index
// and header last (spec sections 2, 5.6, 9). write_material and write_material_memory run through
// it too, so there is one way a material's bytes are laid out.
#include "btfz/stream_writer.hpp"

#include <stdexcept>

#include "btfz/atomic_file.hpp"
#include "chunk_writer.hpp"
#include "crc32c.hpp"
#include "material_writer.hpp"

namespace btfz {

uint32_t material_tile_count(const Material& m, const WriteOptions& opt) {
    if (opt.tile_patches_x == 0 || opt.tile_patches_y == 0) detail::writer_error("tile size must be positive");
    return uint32_t(detail::material_tiling(m, opt).count());
}

std::vector<uint32_t> material_tile_patches(const Material& m, const WriteOptions& opt, uint32_t tile) {
    const uint32_t n = material_tile_count(m, opt);
    if (tile >= n)
        throw std::out_of_range("btfz: tile " + std::to_string(tile) + " does not exist (the material has " +
                                std::to_string(n) + " tiles)");
    return detail::material_tiling(m, opt).patches(tile);
}

struct MaterialStreamWriter::Impl {
    std::string path;
    std::unique_ptr<AtomicFile> file;  // null when writing to memory, or after a failure
    std::vector<uint8_t>* memory = nullptr;
    Tiling tiling;
    bool layered = false;
    unsigned drop_bits = 0;  // spec 6.10: LAYQ when > 0
    AssembleOptions aopt;
    uint32_t K = 0;
    Shape shape;
    std::vector<uint32_t> ranks;  // per channel (spec 6.9): locations are < m1 m2 nL nV, or m1 m2 r (joint)
    std::vector<char> names;
    std::vector<uint32_t> tau;
    std::vector<RawChunk> extras;  // written after the last tile
    std::unique_ptr<detail::ChunkWriter> out;
    uint32_t next = 0;
    bool finished = false, broken = false;

    std::string who() const { return "btfz stream writer: " + (memory ? std::string("(memory)") : path) + ": "; }
    [[noreturn]] void misuse(const std::string& what) const { throw std::logic_error(who() + what); }
    [[noreturn]] void bad(const std::string& what) const { throw std::invalid_argument(who() + what); }
    void usable(const char* call) const {
        if (finished) misuse(std::string(call) + " after finish()");
        if (broken) misuse(std::string(call) + " after an earlier write failed (the temporary is removed)");
    }

    void open(const Material& h, const WriteOptions& opt) {
        detail::check_material_header(h, opt);
        extras = detail::extra_chunks(h);
        std::vector<RawChunk> head = detail::header_chunks(h, opt, &ranks);
        tiling = detail::material_tiling(h, opt);
        layered = opt.streams == StreamEncoding::Layered;
        drop_bits = opt.value_drop_bits;
        K = h.K;
        shape = h.shape();
        for (const SparseChannel& ch : h.channels) {
            names.push_back(ch.name);
            tau.push_back(ch.tau);
        }
        const uint64_t count = head.size() + tiling.count() * h.channels.size() * 4 + extras.size();
        if (count > 0xFFFFFFFFu) bad(std::to_string(count) + " chunks, more than the index can hold (2^32 - 1): use larger tiles");
        detail::SinkWrite sink;
        if (memory) {
            memory->clear();
            sink = detail::memory_sink(*memory);
        } else {
            file = std::make_unique<AtomicFile>(path);
            AtomicFile* f = file.get();
            sink = [f](uint64_t offset, const uint8_t* data, size_t n) { f->write_at(offset, data, n); };
        }
        aopt = AssembleOptions{layout::kKindMaterial, detail::material_minor(opt, ranks, h.pre.ratio_chroma, h.pre.normalize), opt.compress, opt.zstd_level};
        out = std::make_unique<detail::ChunkWriter>(std::move(sink), count, aopt);
        for (const RawChunk& c : head) out->add(c);
    }

    // Runs a write; any failure leaves the writer broken and the temporary removed.
    template <class F>
    void guarded(F&& f) {
        try {
            f();
        } catch (...) {
            broken = true;
            file.reset();
            throw;
        }
    }
    void write(const std::vector<RawChunk>& chunks) {
        guarded([&] {
            out->add_all(chunks);
        });
    }

    void exists(uint32_t t) const {
        if (t >= tiling.count())
            throw std::out_of_range(who() + "tile " + std::to_string(t) + " does not exist (the material has " +
                                    std::to_string(tiling.count()) + " tiles)");
    }

    void check_order(uint32_t t) const {
        if (t >= tiling.count())
            bad("tile " + std::to_string(t) + " does not exist (the material has " + std::to_string(tiling.count()) + " tiles)");
        if (t != next)
            misuse("tile " + std::to_string(t) + " given, tile " + std::to_string(next) +
                   " expected next (tiles go in tile order, each once)");
    }

    void check_tile(uint32_t t, const std::vector<TileData>& ch) const {
        if (ch.size() != names.size())
            bad("tile " + std::to_string(t) + ": " + std::to_string(ch.size()) + " channels given, the material has " +
                std::to_string(names.size()));
        const uint64_t P = tiling.patch_count(t);
        for (size_t c = 0; c < ch.size(); ++c) {
            const TileData& d = ch[c];
            const std::string at = "tile " + std::to_string(t) + ", channel " + names[c] + ": ";
            if (!d.patches.empty() && d.patches != tiling.patches(t)) bad(at + "patches differ from tile_patches(" + std::to_string(t) + ")");
            if (d.membership.size() != P)
                bad(at + "membership has " + std::to_string(d.membership.size()) + " entries, the tile has " + std::to_string(P) + " patches");
            if (d.counts.size() != P)
                bad(at + "counts has " + std::to_string(d.counts.size()) + " entries, the tile has " + std::to_string(P) + " patches");
            uint64_t n = 0;
            for (uint64_t q = 0; q < P; ++q) {
                if (d.membership[q] >= K)
                    bad(at + "patch " + std::to_string(q) + " of the tile: membership " + std::to_string(d.membership[q]) +
                        " is not < K = " + std::to_string(K));
                if (d.counts[q] > tau[c])
                    bad(at + "patch " + std::to_string(q) + " of the tile: count " + std::to_string(d.counts[q]) +
                        " exceeds tau = " + std::to_string(tau[c]));
                n += d.counts[q];
            }
            if (d.locations.size() != n || d.values.size() != n)
                bad(at + std::to_string(d.locations.size()) + " locations and " + std::to_string(d.values.size()) +
                    " values given, the counts sum to " + std::to_string(n));
            const bool joint = ranks[c] != 0;
            const uint64_t core = detail::core_size(shape, ranks[c]);
            for (size_t i = 0; i < d.locations.size(); ++i)
                if (d.locations[i] >= core)
                    bad(at + "location " + std::to_string(i) + " is " + std::to_string(d.locations[i]) +
                        (joint ? ", not < m1*m2*r = " : ", not < m1*m2*nL*nV = ") + std::to_string(core));
        }
    }
};

MaterialStreamWriter::MaterialStreamWriter(const std::string& path, const Material& header, const WriteOptions& opt)
    : impl_(std::make_unique<Impl>()) {
    impl_->path = path;
    impl_->open(header, opt);
}

MaterialStreamWriter::MaterialStreamWriter(std::vector<uint8_t>& out, const Material& header, const WriteOptions& opt)
    : impl_(std::make_unique<Impl>()) {
    impl_->memory = &out;
    impl_->open(header, opt);
}

MaterialStreamWriter::~MaterialStreamWriter() = default;  // AtomicFile removes an uncommitted temporary
MaterialStreamWriter::MaterialStreamWriter(MaterialStreamWriter&&) noexcept = default;
MaterialStreamWriter& MaterialStreamWriter::operator=(MaterialStreamWriter&&) noexcept = default;

uint32_t MaterialStreamWriter::tile_count() const { return uint32_t(impl_->tiling.count()); }
uint32_t MaterialStreamWriter::next_tile() const { return impl_->next; }
uint32_t MaterialStreamWriter::tile_patch_count(uint32_t tile) const {
    impl_->exists(tile);
    return uint32_t(impl_->tiling.patch_count(tile));
}
std::vector<uint32_t> MaterialStreamWriter::tile_patches(uint32_t tile) const {
    impl_->exists(tile);
    return impl_->tiling.patches(tile);
}
bool MaterialStreamWriter::finished() const { return impl_->finished; }
const std::string& MaterialStreamWriter::path() const { return impl_->path; }
uint64_t MaterialStreamWriter::bytes_written() const { return impl_->out ? impl_->out->end() : 0; }

namespace {
// One zstd context per thread for encode_tile (contexts do not change the output).
struct ThreadZstd {
    ZSTD_CCtx* ctx = nullptr;
    ~ThreadZstd() { ZSTD_freeCCtx(ctx); }
};
}  // namespace

EncodedTile MaterialStreamWriter::encode_tile(uint32_t tile, const std::vector<TileData>& channels) const {
    const Impl& w = *impl_;  // only what the constructor set: safe on several threads
    if (tile >= w.tiling.count())
        w.bad("tile " + std::to_string(tile) + " does not exist (the material has " + std::to_string(w.tiling.count()) + " tiles)");
    w.check_tile(tile, channels);
    std::vector<RawChunk> chunks;
    detail::TileEncoder enc(w.layered, w.drop_bits);
    for (size_t c = 0; c < channels.size(); ++c) {
        const TileData& d = channels[c];
        uint64_t first = 0;
        for (size_t q = 0; q < d.counts.size(); ++q) {
            enc.patch(d.membership[q], d.counts[q], d.locations.data() + first, d.values.data() + first);
            first += d.counts[q];
        }
        enc.emit(uint8_t(c), tile, chunks);
    }
    thread_local ThreadZstd z;
    EncodedTile e;
    e.writer_ = &w;
    e.tile_ = tile;
    for (RawChunk& c : chunks) {
        EncodedTile::Chunk k;
        k.type = c.type;
        k.channel = c.channel;
        k.uncompressed = c.payload.size();
        std::vector<uint8_t> frame;
        k.zstd = detail::compress_payload(z.ctx, c, w.aopt, frame);
        k.bytes = k.zstd ? std::move(frame) : std::move(c.payload);
        k.crc = crc32c(k.bytes.data(), k.bytes.size());
        e.chunks_.push_back(std::move(k));
    }
    return e;
}

void MaterialStreamWriter::add_encoded(EncodedTile&& e) {
    Impl& w = *impl_;
    w.usable("add_encoded");
    if (e.writer_ != &w)
        w.misuse("tile " + std::to_string(e.tile_) + (e.writer_ ? " was encoded by another writer" : " is not an encoded tile (added already?)"));
    w.check_order(e.tile_);
    w.guarded([&] {
        for (const EncodedTile::Chunk& k : e.chunks_)
            w.out->add_stored(k.type, k.channel, e.tile_, k.zstd, k.crc, k.uncompressed, k.bytes.data(), k.bytes.size());
    });
    ++w.next;
    e.chunks_.clear();
    e.writer_ = nullptr;
}

void MaterialStreamWriter::add_tile(uint32_t tile, const std::vector<TileData>& channels) {
    Impl& w = *impl_;
    w.usable("add_tile");
    w.check_order(tile);
    add_encoded(encode_tile(tile, channels));
}

void MaterialStreamWriter::finish() {
    Impl& w = *impl_;
    if (w.finished) w.misuse("finish() called twice");
    w.usable("finish()");
    if (w.next != w.tiling.count())
        w.misuse("finish() with tiles missing: " + std::to_string(w.next) + " of " + std::to_string(w.tiling.count()) +
                 " tiles added, tile " + std::to_string(w.next) + " is next");
    w.write(w.extras);
    try {
        w.out->finish();
        if (w.file) w.file->commit();
    } catch (...) {
        w.broken = true;
        w.file.reset();
        throw;
    }
    w.file.reset();
    w.finished = true;
}

// write_material and write_material_memory: the whole material's tiles, encoded straight from its
// streams (checked once up front) into the same writer.
struct MaterialStreamWriterAccess {
    static void write_all(MaterialStreamWriter& w, const Material& m, const WriteOptions& opt) {
        MaterialStreamWriter::Impl& s = *w.impl_;
        // With an external ensemble the locations' bound (its dictionary kind) is known only now
        // that the header is written; a failure removes the temporary.
        if (!opt.external_ensemble.empty()) s.guarded([&] { detail::check_material_streams(m, s.ranks); });
        const auto first = detail::first_coefficients(m);
        // Tiles go to the writer in groups of about 16 MB of payloads, so that their chunks can be
        // compressed on several threads (ChunkWriter::add_all); only a group is held at a time.
        std::vector<RawChunk> chunks;
        uint64_t held = 0;
        for (uint32_t t = 0; t < s.tiling.count(); ++t) {
            const size_t before = chunks.size();
            detail::material_tile_chunks(m, s.tiling, first, opt, t, chunks);
            for (size_t i = before; i < chunks.size(); ++i) held += chunks[i].payload.size();
            if (held >= (16u << 20) || t + 1 == s.tiling.count()) {
                s.write(chunks);
                chunks.clear();
                held = 0;
            }
            ++s.next;
        }
        w.finish();
    }
};

namespace {
std::vector<uint32_t> embedded_ranks(const Material& m) {
    std::vector<uint32_t> r;
    for (const SparseChannel& ch : m.channels) r.push_back(ch.ensemble.joint_rank);
    return r;
}
}  // namespace

std::vector<uint8_t> write_material_memory(const Material& m, const WriteOptions& opt) {
    detail::check_material_header(m, opt);
    if (opt.external_ensemble.empty()) detail::check_material_streams(m, embedded_ranks(m));
    std::vector<uint8_t> out;
    MaterialStreamWriter w(out, m, opt);
    MaterialStreamWriterAccess::write_all(w, m, opt);
    return out;
}

void write_material(const std::string& path, const Material& m, const WriteOptions& opt) {
    detail::check_material_header(m, opt);
    if (opt.external_ensemble.empty()) detail::check_material_streams(m, embedded_ranks(m));
    MaterialStreamWriter w(path, m, opt);
    MaterialStreamWriterAccess::write_all(w, m, opt);
}

}  // namespace btfz
