// The .btfz container v1 (spec/btfz-v1.md): write and read materials and ensemble-only files.
// Readers never trust a size from the file; every failure is a FormatError naming the chunk, the
// byte offset and what was expected.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/issues.hpp"
#include "btfz/model.hpp"

namespace btfz {

// What a FormatError is about, coarse enough for the C API's return codes.
enum class ErrorKind { BadHeader, Version, Truncated, Corrupt, Limits, Unsupported, MissingEnsemble };

struct FormatError : std::runtime_error {
    FormatError(ErrorKind kind, int issue_id, std::string chunk, uint64_t offset, const std::string& message);
    ErrorKind kind;
    int issue_id;        // spec section "Validation"
    std::string chunk;   // e.g. "header", "index", "LOCS[U] tile 3"
    uint64_t offset;     // absolute byte offset in the file
};

// A file could not be opened, read or written (not a format problem).
struct IoError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// How LOCS and VALS are stored (spec 6.6 and 6.8). Layered (v1.1) stores the same streams in
// magnitude layers, sorted deltas and byte planes: smaller after zstd, read by v1.1 readers only.
// Plain writes a v1.0 file, byte-identical to what 1.0 writers produce. A material with any joint
// angular channel (Ensemble::joint_rank > 0, spec 6.9; kinds may differ per channel) is written as
// v1.2 with either encoding.
enum class StreamEncoding { Plain, Layered };

// How the per-pair normalisation is stored (spec 6.2, 6.12). F32: NORM, f32 mean and stddev, 8 nL nV
// bytes. F16 (v1.4): NRMH, each number rounded to the nearest f16 (ties to even) and stored in two
// byte planes (high bytes, then low bytes), 4 nL nV bytes, about a third of NORM after zstd at the
// UBO2014 direction set; the file is then a 1.4 file. A reader decodes the rounded numbers, so an
// encoder that wants decode(encode(x)) consistent normalises with norm_table_f16(pre) (btfz compress
// does). Ignored for a material that is not normalised (it has no table).
enum class NormTable { F32, F16 };

struct WriteOptions {
    uint32_t tile_patches_x = 8, tile_patches_y = 8;  // spatial tile size, in patches
    StreamEncoding streams = StreamEncoding::Layered;
    // Spec 6.10 (v1.3): 0 stores values as exact f16 (LAYV or VALS); d = 1..10 stores each layered
    // value as a u8 code, its f16 bit pattern rounded to a multiple of 2^d below the patch's largest
    // |value| (LAYQ, a 1.3 file; needs streams = Layered). The decoded values are what
    // quantise_values(m, d) gives: the relative error of a value is at most 2^(d - 10) (normal f16),
    // and values below the patch's range (about scale 2^-(127 2^d / 1024)), and zeros, are dropped.
    unsigned value_drop_bits = 0;
    NormTable norm_table = NormTable::F32;  // NORM (f32) or NRMH (f16, a 1.4 file), spec 6.12
    int zstd_level = 6;
    bool compress = true;  // zstd per chunk where it is smaller than the raw payload
    // When set, the material does not embed its dictionaries: it names this ensemble file (written
    // by write_ensemble) by content hash. The material's ensembles must equal the file's, bit for bit
    // in fp16, channel by channel name; each channel's dictionary kind (joint_rank) is the ensemble
    // file's channel of that name.
    std::string external_ensemble;
};

// Limits a reader enforces before it allocates (spec section "Reader limits").
struct ReadLimits {
    uint64_t max_chunk_bytes = uint64_t(1) << 31;  // uncompressed size of any one chunk
    uint64_t max_total_bytes = uint64_t(1) << 34;  // sum of uncompressed sizes of all chunks
    uint32_t max_chunks = 1u << 20;
};

// Both run through MaterialStreamWriter (btfz/stream_writer.hpp), which also takes a material tile
// by tile, so an encoder need not hold all its streams: the same bytes either way.
void write_material(const std::string& path, const Material& m, const WriteOptions& opt = {});  // atomic
std::vector<uint8_t> write_material_memory(const Material& m, const WriteOptions& opt = {});

// Spec 6.10: the material a reader decodes from a file written with value_drop_bits = drop_bits
// (1..10; 0 gives the material back unchanged): per patch, values quantised in the f16 bit domain
// against the patch's largest |value|, coefficients the codes cannot hold dropped (counts shrink),
// each patch in the canonical order of spec 6.8 (non-increasing |value|, ties by ascending
// location). Idempotent; writing the result gives the same file as writing m.
Material quantise_values(const Material& m, unsigned drop_bits);
// m with each patch of every channel in the canonical order of spec 6.8 (non-increasing |value|,
// ties by ascending location); counts, locations and values otherwise as they are. For writers that
// change values in memory (the allocation reads a patch's list in this order).
Material canonical_order(const Material& m);

// Spec 6.12: `pre` with every mean and stddev rounded to the nearest f16 (and back to f32): what a
// reader of a file written with NormTable::F16 decodes. Idempotent. Throws std::invalid_argument (the
// message of norm_table_f16_problem) when the table has no valid f16 form.
Preprocess norm_table_f16(const Preprocess& pre);
// "" when every mean rounds to a finite f16 and every stddev to a finite f16 > 0 (spec 6.12, issue
// 6005), else a message naming the first pair that does not (e.g. a stddev below 2^-25 rounds to 0,
// a value of magnitude >= 65520 to Inf). Sizes are not checked here.
std::string norm_table_f16_problem(const Preprocess& pre);

// Whole material, all tiles. A material that names an external ensemble is resolved from the
// file's folder (the file name recorded in ENSR first, then every .btfz there) by content hash.
Material read_material(const std::string& path, const ReadLimits& limits = {});
// From memory: an external ensemble is looked up in ensemble_dir (empty: not resolvable -> FormatError).
Material read_material_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {},
                              const std::string& ensemble_dir = "");

struct EnsembleChannel {
    char name = 'Y';
    uint32_t tau = 0;
    float epsilon = 0;
    Ensemble ensemble;
};
struct EnsembleSet {
    std::vector<EnsembleChannel> channels;
    std::string training_json;  // training metadata JSON text (skippable chunk "trai")
};
// Every channel's ensemble has the same K and shape (EMET holds one of each); the kind is per channel
// (the EMET channel record's joint_rank, spec 6.9): joint channels are written as DICJ, separable ones
// as DICT, in a v1.2 file when any channel is joint, else in a v1.0 file.
void write_ensemble(const std::string& path, const EnsembleSet& e, const WriteOptions& opt = {});  // atomic

// Removes `final_path.tmp-PID-N` temporaries of writers that are gone (PID not alive, untouched for a
// minute). Every atomic writer of btfz calls it after a successful write. Best effort: never throws;
// a no-op where there are no POSIX process ids.
void remove_stale_temps(const std::string& final_path);
std::vector<uint8_t> write_ensemble_memory(const EnsembleSet& e, const WriteOptions& opt = {});
EnsembleSet read_ensemble(const std::string& path, const ReadLimits& limits = {});
EnsembleSet read_ensemble_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {});

// Content hash (SHA-256) of an ensemble file, spec section "Ensemble identity".
using Hash256 = std::array<uint8_t, 32>;
Hash256 ensemble_file_hash(const std::string& path);
std::string hash_hex(const Hash256& h);

// Spec section 6.7 "Storage formula": coefficient streams (membership, counts,
// locations, values, assuming every patch keeps tau coefficients) plus fp16 dictionaries:
// 2 K (m1^2 + m2^2 + nL^2 + nV^2) per channel when separable (joint_rank 0), 2 K (m1^2 + m2^2 +
// nL nV joint_rank) for joint angular dictionaries (section 6.9).
uint64_t storage_formula_bytes(uint32_t patches, const Shape& s, uint32_t K, const std::vector<uint32_t>& tau_per_channel,
                               uint32_t joint_rank = 0);
// The same with each channel's own kind (spec 6.9): joint_rank_per_channel[c] (0 separable), as
// many as tau_per_channel.
uint64_t storage_formula_bytes(uint32_t patches, const Shape& s, uint32_t K, const std::vector<uint32_t>& tau_per_channel,
                               const std::vector<uint32_t>& joint_rank_per_channel);

struct StorageTerms {
    uint64_t membership = 0, counts = 0, locations = 0, values = 0, dictionary = 0;
    uint64_t total() const { return membership + counts + locations + values + dictionary; }
};
// One channel's terms of the formula.
StorageTerms storage_formula_channel(uint32_t patches, const Shape& s, uint32_t K, uint32_t tau, uint32_t joint_rank = 0);

}  // namespace btfz
