// The checking reader core shared by Reader (stops at the first error: FormatError) and the
// validator (collects every finding, stops only at a fatal one). One code path, so what the
// validator accepts is exactly what readers accept.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "source.hpp"
#include "tiling.hpp"

namespace btfz {

struct Stop {};  // thrown in collecting mode after a fatal finding

class Report {
public:
    explicit Report(bool collect) : collect_(collect) {}
    // Records the finding; in stopping mode an error or fatal throws FormatError, in collecting
    // mode a fatal throws Stop.
    void add(int id, Severity s, const std::string& chunk, int64_t offset, const std::string& msg);
    bool collecting() const { return collect_; }
    std::vector<Message> messages;

private:
    bool collect_;
};

enum Stream { kStreamMemb = 0, kStreamCnts = 1, kStreamLocs = 2, kStreamVals = 3 };

class Decoder {
public:
    Decoder(std::unique_ptr<Source> src, const ReadLimits& lim, bool collect);
    void open();  // header, index, metadata, normalisation, dictionaries, stream table

    // Tile of one channel. Returns false (collecting mode) when a stream could not be read.
    bool tile(size_t c, uint32_t t, TileData& out);
    void check_all_tiles();      // validator: every tile of every channel
    void check_orthonormality(); // validator: warning 7004
    Material read_all();
    std::vector<uint8_t> chunk(size_t i);
    void load_extras(std::vector<ExtraChunk>& out);  // unknown skippable chunks and trai, checked
    void attach(const EnsembleSet& e, const Hash256& hash);
    Hash256 ensemble_hash() const;
    std::string label(size_t i) const;

    std::unique_ptr<Source> src;
    ReadLimits lim;
    Report rep;
    FileHeader hdr;
    uint64_t extent = 0;  // min(file size, file_bytes)
    bool newer_minor = false;
    std::vector<uint32_t> joint_ranks;  // per channel, META / EMET records (spec 6.9): 0 separable, r joint
    std::vector<ChunkInfo> chunks;
    std::vector<bool> usable;
    std::vector<size_t> extras;  // unknown skippable chunks

    // Material files.
    Material mat;
    Tiling tiling;
    bool external = false, attached = false;
    Hash256 ens_hash{};
    std::string ens_name;
    size_t ensr_chunk = 0;
    bool streams_ok = true;
    std::vector<int64_t> stream_slot;  // [(c * tiles + t) * 4 + stream] -> chunk index, -1 missing

    // Ensemble files (and the fp16 payloads of embedded dictionaries, for GPU upload).
    EnsembleSet ens;
    std::vector<uint8_t> emet_raw;
    std::vector<std::vector<uint8_t>> dict_raw;

private:
    void parse_header();
    void parse_index();
    void parse_meta();
    void parse_norm();
    void parse_chrm();  // spec 6.11
    void parse_dicts(size_t channels, uint32_t K, const Shape& s, std::vector<Ensemble*> into);
    void parse_ensr();
    void build_stream_table();
    void parse_emet();
    void parse_trai();
    bool load(size_t i, uint64_t expected, int size_issue, Severity sev, const std::string& why, std::vector<uint8_t>& out);
    // Offset and wording for a problem at byte `pos` of chunk i's uncompressed payload.
    int64_t at(size_t i, uint64_t pos) const;
    std::string where(size_t i, uint64_t pos) const;
    std::vector<size_t> of_type(uint32_t type) const;
};

// External ensembles (spec "Ensemble identity"): files to try, in order: the ENSR name, then the
// other .btfz files of the folder, sorted.
std::vector<std::string> ensemble_candidates(const std::string& dir, const std::string& hint);
std::string folder_of(const std::string& path);

}  // namespace btfz
