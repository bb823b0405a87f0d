// Low level: a list of chunk payloads <-> the bytes of a .btfz file (spec sections "Header",
// "Chunk index", "Alignment", "Checksums"). The writer uses it; so does the conformance generator,
// which edits payloads or bytes to make files with exactly one defect.
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/layout.hpp"

namespace btfz {

struct RawChunk {
    uint32_t type = 0;
    uint8_t channel = layout::kNoChannel;
    uint32_t tile = layout::kNoTile;
    std::vector<uint8_t> payload;  // uncompressed
    bool may_compress = true;      // the assembler still keeps it raw when zstd does not help
};

struct AssembleOptions {
    uint32_t kind = layout::kKindMaterial;
    uint16_t minor = layout::kVersionMinor;
    bool compress = true;
    int zstd_level = 6;
};

// Header, index directly after it, then the payloads in list order, each at a multiple of 64.
std::vector<uint8_t> assemble(const std::vector<RawChunk>& chunks, const AssembleOptions& opt);

// Recomputes every checksum (chunk payloads in bounds, index, header) after the caller edited
// bytes; set chunk_checksums = false to leave the per-chunk ones as they are.
void reseal(std::vector<uint8_t>& file, bool chunk_checksums = true);

// The chunks write_material / write_ensemble assemble (spec section "Chunk order").
std::vector<RawChunk> material_chunks(const Material& m, const WriteOptions& opt);
std::vector<RawChunk> ensemble_chunks(const EnsembleSet& e);

}  // namespace btfz
