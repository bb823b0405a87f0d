// On-demand access to a .btfz file: header, chunk index and metadata at open, chunks and tiles
// when asked. Reads from a file (memory-mapped where the platform allows), memory or a callback.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "btfz/format.hpp"

namespace btfz {

// Reads exactly `size` bytes at `offset` into dst and returns the number read (less means failure:
// IoError). For streaming, pass the full file size and let the callback fail (or wait) for bytes
// that have not arrived: open() needs only the header, index and metadata chunks at the start of
// the file, read_tile(c, t) only the chunks of tile t.
using ReadCallback = std::function<size_t(uint64_t offset, void* dst, size_t size)>;

struct FileHeader {
    uint16_t major = 0, minor = 0;
    uint32_t kind = 0, flags = 0;
    uint64_t file_bytes = 0, index_offset = 0;
    uint32_t chunk_count = 0, index_checksum = 0, header_checksum = 0;
};

struct ChunkInfo {
    uint32_t type = 0;  // four ASCII bytes, little-endian (layout::fourcc)
    uint8_t channel = 0xFF, compression = 0;
    uint16_t flags = 0;
    uint32_t tile = 0xFFFFFFFFu;
    uint32_t checksum = 0;
    uint64_t offset = 0, stored_bytes = 0, uncompressed_bytes = 0;
    uint64_t entry_offset = 0;  // where this entry lies in the index
    std::string type_name() const;  // "META"
    bool critical() const;
};

// One tile of one channel, patches in the tile's order (spec section "Tiles").
struct TileData {
    uint32_t tile = 0;
    std::vector<uint32_t> patches;  // patch indices p = px + patches_x * py
    std::vector<uint8_t> membership;
    std::vector<uint16_t> counts;
    std::vector<uint32_t> locations;
    std::vector<uint16_t> values;
};

class Decoder;

// read_tile, read_chunk and read_all may run on several threads at once when the source is a file
// or memory (a callback must then be thread-safe itself); opening and attach_ensemble may not.
class Reader {
public:
    static std::unique_ptr<Reader> open_file(const std::string& path, const ReadLimits& limits = {});
    // The memory must outlive the Reader (it is not copied).
    static std::unique_ptr<Reader> open_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {});
    static std::unique_ptr<Reader> open_callback(ReadCallback read, uint64_t size, const ReadLimits& limits = {});
    ~Reader();

    const FileHeader& header() const;
    const std::vector<ChunkInfo>& chunks() const;
    bool is_material() const;
    bool is_ensemble() const;

    // Material files: metadata, normalisation and (embedded) dictionaries; streams empty.
    const Material& material() const;
    bool has_external_ensemble() const;
    const Hash256& external_ensemble_hash() const;
    const std::string& external_ensemble_name() const;
    // Supplies the external ensemble (checked against the reference: hash, names, shape, K).
    void attach_ensemble(const EnsembleSet& e, const Hash256& hash);

    uint32_t tile_patches_x() const;  // tile size in patches
    uint32_t tile_patches_y() const;
    uint32_t tiles_x() const;
    uint32_t tiles_y() const;
    uint32_t tile_count() const;
    std::vector<uint32_t> tile_patches(uint32_t tile) const;
    TileData read_tile(size_t channel, uint32_t tile) const;
    Material read_all() const;  // every tile of every channel, in patch order

    // Ensemble files.
    const EnsembleSet& ensemble() const;
    Hash256 ensemble_hash() const;

    // A chunk's payload, checksum-verified and decompressed.
    std::vector<uint8_t> read_chunk(size_t index) const;

private:
    explicit Reader(std::unique_ptr<Decoder> d);
    std::unique_ptr<Decoder> d_;
};

}  // namespace btfz
