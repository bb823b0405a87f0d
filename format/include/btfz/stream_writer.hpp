// Writing a material tile by tile (spec sections 5.6, 6.5, 9): the coefficient streams of a tile go
// to disk as soon as the tile is encoded, so a writer holds one tile's streams at a time, not the
// whole material's. The output is byte-identical to write_material's for the same material
// (write_material and write_material_memory use this writer themselves).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/reader.hpp"  // TileData

namespace btfz {

// Tiles of a material written with `opt` (spec 6.5): tile t = tx + tiles_x * ty.
uint32_t material_tile_count(const Material& m, const WriteOptions& opt);
// The patch indices (p = px + patches_x * py) tile t holds, in the order its streams list them: py
// ascending, then px ascending. std::out_of_range for t >= material_tile_count.
std::vector<uint32_t> material_tile_patches(const Material& m, const WriteOptions& opt, uint32_t tile);

class MaterialStreamWriter;

// One tile's chunks, encoded, compressed and checksummed by MaterialStreamWriter::encode_tile and
// waiting for add_encoded. Move-only in practice (it holds the tile's stored bytes); opaque.
class EncodedTile {
public:
    uint32_t tile() const { return tile_; }
    uint64_t stored_bytes() const {
        uint64_t n = 0;
        for (const Chunk& c : chunks_) n += c.bytes.size();
        return n;
    }

private:
    friend class MaterialStreamWriter;
    struct Chunk {
        uint32_t type = 0;
        uint8_t channel = 0;
        bool zstd = false;
        uint32_t crc = 0;
        uint64_t uncompressed = 0;
        std::vector<uint8_t> bytes;  // as stored
    };
    const void* writer_ = nullptr;  // the writer that encoded it
    uint32_t tile_ = 0;
    std::vector<Chunk> chunks_;
};

// Usage:
//   MaterialStreamWriter w(path, header, opt);   // header: a Material whose streams are empty
//   for (uint32_t t = 0; t < w.tile_count(); ++t) {
//       std::vector<TileData> ch(header.channels.size());   // per channel, for w.tile_patches(t)
//       ... fill ch[c].membership, counts, locations, values ...
//       w.add_tile(t, ch);
//   }
//   w.finish();                                  // the file appears at path only now
//
// The constructor takes everything known before encoding from `header`: size, patch size,
// directions, pre-processing and NORM, K, and per channel name, tau, epsilon, error model,
// encoded_with_fp16 and the ensemble (or opt.external_ensemble: ENSR), writer, settings and the
// extra (skippable) chunks, which are written after the last tile. The channels' membership,
// counts, locations and values are not read. It checks all of it (std::invalid_argument, as
// write_material does), then creates the temporary `path.tmp-PID-N` in the target's folder
// (IoError) and writes the header chunks; the index is reserved at offset 64 (the chunk count is
// known from the tile and channel counts) and written by finish().
//
// Errors: bad data is std::invalid_argument, misuse (a tile out of order, add_tile after finish,
// finish twice or with tiles missing) std::logic_error, both naming the path, the tile and the
// channel; nothing is written and the writer stays usable after either. A failed write or rename
// is an IoError; the temporary is removed and the writer is then unusable. Destroying the writer
// without a successful finish() removes the temporary: no file appears at the target.
// One thread at a time, except encode_tile (see there); a moved-from writer may only be destroyed
// or assigned to.
class MaterialStreamWriter {
public:
    MaterialStreamWriter(const std::string& path, const Material& header, const WriteOptions& opt = {});
    // Into memory instead of a file: `out` is cleared, holds the whole file after finish() (the same
    // bytes the file would have) and must outlive the writer.
    MaterialStreamWriter(std::vector<uint8_t>& out, const Material& header, const WriteOptions& opt = {});
    ~MaterialStreamWriter();
    MaterialStreamWriter(MaterialStreamWriter&&) noexcept;
    MaterialStreamWriter& operator=(MaterialStreamWriter&&) noexcept;

    uint32_t tile_count() const;
    uint32_t next_tile() const;                           // the tile add_tile expects; tile_count() when all are in
    std::vector<uint32_t> tile_patches(uint32_t tile) const;  // material_tile_patches (std::out_of_range past the last tile)
    uint32_t tile_patch_count(uint32_t tile) const;           // tile_patches(tile).size()

    // Tile `tile` (must be next_tile()), encoded and written: one TileData per channel, in the
    // header's channel order.
    // For each channel: membership and counts one per patch of the tile in tile_patches(tile)
    // order (each membership < K, each count <= the channel's tau); locations and values
    // sum(counts) entries, patch after patch, each location < m1*m2*nL*nV, values fp16 bits.
    // Within a patch the coefficients may be in any order: they are stored in the spec's order
    // (decreasing |value|, ties in the given order; layered: spec 6.8). TileData::tile is not
    // read; TileData::patches, when not empty, must equal tile_patches(tile).
    void add_tile(uint32_t tile, const std::vector<TileData>& channels);

    // add_tile in two steps, so tiles can be compressed on several threads: encode_tile checks
    // the data as add_tile does (std::invalid_argument), encodes and compresses (zstd) the tile's
    // chunks; it may run for any tiles in any order, on several threads at once, also while
    // another thread calls add_encoded. add_encoded writes them; tiles still go in tile order
    // (std::logic_error otherwise, or for a tile encoded by another writer or added already).
    // add_tile(t, c) is add_encoded(encode_tile(t, c)); the bytes are the same either way.
    EncodedTile encode_tile(uint32_t tile, const std::vector<TileData>& channels) const;
    void add_encoded(EncodedTile&& tile);

    // Index and header, flush to disk, atomic rename over the target.
    void finish();
    bool finished() const;

    const std::string& path() const;  // "" for memory
    uint64_t bytes_written() const;   // bytes so far, the reserved header and index included (the file size once finished)

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    friend struct MaterialStreamWriterAccess;
};

}  // namespace btfz
