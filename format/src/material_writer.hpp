// The material writer's parts that write_material, material_chunks and MaterialStreamWriter share:
// model checks, the chunks before the tiles (META, NORM, DICT or ENSR), the per-tile stream chunks
// and the pass-through skippable chunks (spec sections 5.6, 6.1 .. 6.8).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/container.hpp"
#include "bytes.hpp"
#include "tiling.hpp"

namespace btfz::detail {

[[noreturn]] void writer_error(const std::string& what);  // std::invalid_argument "btfz writer: ..."

// Everything about a material a writer can check except its coefficient streams.
void check_material_header(const Material& m, const WriteOptions& opt);
// The streams of the whole material (one entry per patch, sum(counts) coefficients, every
// location < the core size of the channel's dictionary kind: core_size(shape, ranks[c]) below).
void check_material_streams(const Material& m, const std::vector<uint32_t>& ranks);

// META, NORM or NRMH (when normalising, by opt.norm_table), then DICT (DICJ for joint dictionaries) per channel or ENSR (reads
// and checks the external ensemble). Streams are not read. ranks_out: each channel's joint_rank
// (its META channel record, spec 6.9; 0 separable), taken from the embedded or the external ensemble.
std::vector<RawChunk> header_chunks(const Material& m, const WriteOptions& opt, std::vector<uint32_t>* ranks_out = nullptr);
// The material's skippable pass-through chunks, checked (written after the last tile).
std::vector<RawChunk> extra_chunks(const Material& m);

inline Tiling material_tiling(const Material& m, const WriteOptions& opt) {
    return Tiling{m.patches_x(), m.patches_y(), opt.tile_patches_x, opt.tile_patches_y};
}
bool any_joint(const std::vector<uint32_t>& ranks);
// 1.0 plain, 1.1 layered, 1.2 any channel joint, 1.3 quantised values (LAYQ) or ratio chroma (CHRM),
// 1.4 the f16 normalisation table (NRMH: normalised and opt.norm_table F16)
uint16_t material_minor(const WriteOptions& opt, const std::vector<uint32_t>& ranks, bool ratio_chroma, bool normalize);
// Locations are < this (spec 6.6, 6.9): m1 m2 nL nV separable, m1 m2 r joint.
uint64_t core_size(const Shape& s, uint32_t joint_rank);

// One channel of one tile: patch after patch in the tile's row order, then the four chunks.
class TileEncoder {
public:
    // Spec 6.8 when layered; with drop_bits > 0 (layered only) the values go to LAYQ (spec 6.10).
    explicit TileEncoder(bool layered, unsigned drop_bits = 0) : layered_(layered), drop_(drop_bits) {}
    // A patch's coefficients in any order; they are stored by decreasing |value| (plain, ties in
    // the given order) or in the layered order of spec 6.8.
    void patch(uint8_t membership, uint16_t count, const uint32_t* locations, const uint16_t* values);
    // Appends MEMB, CNTS, LOCS, VALS (or LAYL, LAYV or LAYQ) and starts over.
    void emit(uint8_t channel, uint32_t tile, std::vector<RawChunk>& out);

private:
    bool layered_;
    unsigned drop_;
    bytes::Out memb_, cnts_, locs_, vals_, scales_, codes_;
    std::vector<uint32_t> order_, qloc_;
    std::vector<uint16_t> qval_;
    std::vector<uint8_t> qcode_;
};

// First coefficient of each patch, per channel: [c][p], p = 0 .. patch_count.
std::vector<std::vector<uint64_t>> first_coefficients(const Material& m);
// Appends the chunks of tile t of a whole, checked material (every channel).
void material_tile_chunks(const Material& m, const Tiling& tiling, const std::vector<std::vector<uint64_t>>& first,
                          const WriteOptions& opt, uint32_t t, std::vector<RawChunk>& out);
// Spec 6.10: one patch's coefficients quantised with drop_bits d (1..10): the kept ones' locations,
// decoded values and codes (in the given order, dropped ones removed) and the patch's scale (0 when
// none is kept).
uint16_t quantise_patch(unsigned d, uint32_t count, const uint32_t* loc, const uint16_t* val, std::vector<uint32_t>& out_loc,
                        std::vector<uint16_t>& out_val, std::vector<uint8_t>& out_code);

}  // namespace btfz::detail
