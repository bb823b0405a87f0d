// Public reading API: Reader (on demand), read_material / read_ensemble (whole files) and the
// resolution of external ensembles by content hash.
#include <algorithm>
#include <filesystem>

#include "btfz/layout.hpp"
#include "decoder.hpp"

namespace btfz {
namespace {
std::string what_of(const std::string& chunk, uint64_t offset, const std::string& message, int id) {
    return chunk + " at byte " + std::to_string(offset) + ": " + message + " [issue " + std::to_string(id) + "]";
}

std::unique_ptr<Decoder> opened(std::unique_ptr<Source> s, const ReadLimits& lim) {
    auto d = std::make_unique<Decoder>(std::move(s), lim, false);
    d->open();
    return d;
}

// External ensemble: the name recorded in ENSR first, then every other .btfz in the folder
// (sorted, so the choice is reproducible); the first ensemble file whose hash matches wins.
}  // namespace

std::vector<std::string> ensemble_candidates(const std::string& dir, const std::string& hint) {
    namespace fs = std::filesystem;
    std::vector<std::string> candidates;
    if (!hint.empty()) candidates.push_back((fs::path(dir) / hint).string());
    std::error_code ec;
    std::vector<std::string> others;
    for (fs::directory_iterator it(dir.empty() ? "." : dir, ec), end; !ec && it != end; it.increment(ec))
        if (it->path().extension() == ".btfz" && it->path().filename() != hint) others.push_back(it->path().string());
    std::sort(others.begin(), others.end());
    candidates.insert(candidates.end(), others.begin(), others.end());
    return candidates;
}

namespace {
bool resolve(Reader& r, const std::string& dir) {
    for (const auto& c : ensemble_candidates(dir, r.external_ensemble_name())) {
        try {
            auto e = Reader::open_file(c);
            if (!e->is_ensemble()) continue;
            const Hash256 h = e->ensemble_hash();
            if (h != r.external_ensemble_hash()) continue;
            r.attach_ensemble(e->ensemble(), h);
            return true;
        } catch (const std::exception&) {
            continue;  // unreadable or broken candidates are simply not the ensemble
        }
    }
    return false;
}

}  // namespace

std::string folder_of(const std::string& path) {
    const std::filesystem::path p(path);
    return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

FormatError::FormatError(ErrorKind k, int id, std::string c, uint64_t off, const std::string& message)
    : std::runtime_error(what_of(c, off, message, id)), kind(k), issue_id(id), chunk(std::move(c)), offset(off) {}

std::string ChunkInfo::type_name() const {
    std::string s;
    for (int i = 0; i < 4; ++i) {
        const char c = char((type >> (8 * i)) & 0xFF);
        s += (c >= 0x20 && c < 0x7F) ? c : '?';
    }
    return s;
}
bool ChunkInfo::critical() const { return (type & 0xFF) >= 'A' && (type & 0xFF) <= 'Z'; }

Reader::Reader(std::unique_ptr<Decoder> d) : d_(std::move(d)) {}
Reader::~Reader() = default;

std::unique_ptr<Reader> Reader::open_file(const std::string& path, const ReadLimits& limits) {
    return std::unique_ptr<Reader>(new Reader(opened(open_file_source(path), limits)));
}
std::unique_ptr<Reader> Reader::open_memory(const uint8_t* data, size_t size, const ReadLimits& limits) {
    return std::unique_ptr<Reader>(new Reader(opened(memory_source(data, size), limits)));
}
std::unique_ptr<Reader> Reader::open_callback(ReadCallback read, uint64_t size, const ReadLimits& limits) {
    return std::unique_ptr<Reader>(new Reader(opened(callback_source(std::move(read), size), limits)));
}

const FileHeader& Reader::header() const { return d_->hdr; }
const std::vector<ChunkInfo>& Reader::chunks() const { return d_->chunks; }
bool Reader::is_material() const { return d_->hdr.kind == layout::kKindMaterial; }
bool Reader::is_ensemble() const { return d_->hdr.kind == layout::kKindEnsemble; }
const Material& Reader::material() const {
    if (!is_material()) throw std::logic_error("btfz: not a material file");
    return d_->mat;
}
bool Reader::has_external_ensemble() const { return is_material() && d_->external; }
const Hash256& Reader::external_ensemble_hash() const { return d_->ens_hash; }
const std::string& Reader::external_ensemble_name() const { return d_->ens_name; }
void Reader::attach_ensemble(const EnsembleSet& e, const Hash256& hash) { d_->attach(e, hash); }
uint32_t Reader::tile_patches_x() const { return d_->tiling.tile_x; }
uint32_t Reader::tile_patches_y() const { return d_->tiling.tile_y; }
uint32_t Reader::tiles_x() const { return d_->tiling.tiles_x(); }
uint32_t Reader::tiles_y() const { return d_->tiling.tiles_y(); }
uint32_t Reader::tile_count() const { return uint32_t(d_->tiling.count()); }
std::vector<uint32_t> Reader::tile_patches(uint32_t t) const {
    if (t >= tile_count()) throw std::out_of_range("btfz: tile index");
    return d_->tiling.patches(t);
}
TileData Reader::read_tile(size_t channel, uint32_t tile) const {
    if (!is_material() || channel >= d_->mat.channels.size() || tile >= tile_count()) throw std::out_of_range("btfz: channel or tile index");
    TileData t;
    d_->tile(channel, tile, t);
    return t;
}
Material Reader::read_all() const { return d_->read_all(); }
const EnsembleSet& Reader::ensemble() const {
    if (!is_ensemble()) throw std::logic_error("btfz: not an ensemble file");
    return d_->ens;
}
Hash256 Reader::ensemble_hash() const {
    if (!is_ensemble()) throw std::logic_error("btfz: not an ensemble file");
    return d_->ensemble_hash();
}
std::vector<uint8_t> Reader::read_chunk(size_t index) const { return d_->chunk(index); }

Material read_material(const std::string& path, const ReadLimits& limits) {
    auto r = Reader::open_file(path, limits);
    if (!r->is_material()) throw FormatError(ErrorKind::Corrupt, issue::kUnknownKind, "header", layout::header::kind, "an ensemble file, expected a material");
    if (r->has_external_ensemble()) resolve(*r, folder_of(path));
    return r->read_all();
}

Material read_material_memory(const uint8_t* data, size_t size, const ReadLimits& limits, const std::string& ensemble_dir) {
    auto r = Reader::open_memory(data, size, limits);
    if (!r->is_material()) throw FormatError(ErrorKind::Corrupt, issue::kUnknownKind, "header", layout::header::kind, "an ensemble file, expected a material");
    if (r->has_external_ensemble() && !ensemble_dir.empty()) resolve(*r, ensemble_dir);
    return r->read_all();
}

EnsembleSet read_ensemble(const std::string& path, const ReadLimits& limits) {
    auto r = Reader::open_file(path, limits);
    if (!r->is_ensemble()) throw FormatError(ErrorKind::Corrupt, issue::kUnknownKind, "header", layout::header::kind, "a material file, expected an ensemble");
    return r->ensemble();
}
EnsembleSet read_ensemble_memory(const uint8_t* data, size_t size, const ReadLimits& limits) {
    auto r = Reader::open_memory(data, size, limits);
    if (!r->is_ensemble()) throw FormatError(ErrorKind::Corrupt, issue::kUnknownKind, "header", layout::header::kind, "a material file, expected an ensemble");
    return r->ensemble();
}

Hash256 ensemble_file_hash(const std::string& path) { return Reader::open_file(path)->ensemble_hash(); }

std::string hash_hex(const Hash256& h) {
    static const char* d = "0123456789abcdef";
    std::string s;
    for (uint8_t b : h) { s += d[b >> 4]; s += d[b & 15]; }
    return s;
}

}  // namespace btfz
