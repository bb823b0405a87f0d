// `btfz info` reports (spec section "Tool output"): metadata, chunk table, per-stream sizes beside
// the storage formula, and what the file holds outside the formula.
#include "btfz/info.hpp"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

#include "btfz/layout.hpp"
#include "btfz/reader.hpp"
#include "json.hpp"
#include "json_valid.hpp"

namespace btfz {
namespace {
using namespace layout;

struct Sizes {
    uint64_t uncompressed = 0, stored = 0, formula = 0;
};
struct ChannelInfo {
    char name = '?';
    uint32_t tau = 0;
    float epsilon = 0;
    uint64_t coefficients = 0;
    Sizes stream[4], dict;
    uint32_t joint_rank = 0;  // spec 6.9: the channel record's kind, 0 separable
    bool quantised = false;   // spec 6.10: some tile's values are LAYQ codes
};
const char* kStreamNames[4] = {"membership", "counts", "locations", "values"};

struct Summary {
    const Reader& r;
    std::vector<ChannelInfo> ch;
    uint64_t file = 0, formula = 0, dict_formula = 0;
    uint32_t joint_rank = 0;  // spec 6.9: the largest channel joint_rank (0: every channel separable)
    bool mixed = false;       // channels of different kinds or ranks
    Sizes norm_table;          // NORM or NRMH (spec 6.2, 6.12), uncompressed and stored
    bool norm_half = false;    // the table is NRMH (f16 byte planes)
    uint64_t norm = 0, directions = 0, meta_rest = 0, header_index = 0, padding = 0, other = 0, stored_total = 0;

    explicit Summary(const Reader& rd) : r(rd) {
        file = r.header().file_bytes;
        header_index = kHeaderBytes + uint64_t(r.chunks().size()) * kEntryBytes;
        uint32_t K = 0;
        Shape s;
        uint32_t patches = 0;
        if (r.is_material()) {
            const Material& m = r.material();
            K = m.K; s = m.shape(); patches = m.patch_count();
            for (const auto& c : m.channels) ch.push_back(ChannelInfo{c.name, c.tau, c.epsilon, 0, {}, {}, c.ensemble.joint_rank});
        } else {
            const EnsembleSet& e = r.ensemble();
            K = e.channels[0].ensemble.K; s = e.channels[0].ensemble.shape;
            for (const auto& c : e.channels) ch.push_back(ChannelInfo{c.name, c.tau, c.epsilon, 0, {}, {}, c.ensemble.joint_rank});
        }
        for (const auto& c : r.chunks()) {
            stored_total += c.stored_bytes;
            const bool has_ch = c.channel < ch.size();
            if (c.type == kMEMB && has_ch) add(ch[c.channel].stream[0], c);
            else if (c.type == kCNTS && has_ch) add(ch[c.channel].stream[1], c);
            // The layered encoding (spec 6.8) stores the same streams, exactly as large uncompressed.
            else if ((c.type == kLOCS || c.type == kLAYL) && has_ch) add(ch[c.channel].stream[2], c), ch[c.channel].coefficients += c.uncompressed_bytes / 3;
            // Quantised values (spec 6.10) are smaller uncompressed too: 4 + 2 P' + N bytes, not 2 N.
            else if ((c.type == kVALS || c.type == kLAYV || c.type == kLAYQ) && has_ch) add(ch[c.channel].stream[3], c), ch[c.channel].quantised |= c.type == kLAYQ;
            else if ((c.type == kDICT || c.type == kDICJ) && has_ch) add(ch[c.channel].dict, c);
            else if (c.type == kNORM || c.type == kNRMH) {
                norm += c.stored_bytes;
                add(norm_table, c);
                norm_half |= c.type == kNRMH;
            }
            else if (c.type == kMETA) {
                meta_rest += c.stored_bytes;
                directions += 8ull * (r.material().lights.size() + r.material().views.size());
            } else if (c.type == kEMET) meta_rest += c.stored_bytes;
            else other += c.stored_bytes;
        }
        for (auto& c : ch) {
            joint_rank = std::max(joint_rank, c.joint_rank);
            mixed |= c.joint_rank != ch[0].joint_rank;
            const StorageTerms t = storage_formula_channel(patches, s, K, c.tau, c.joint_rank);
            c.stream[0].formula = r.is_material() ? t.membership : 0;
            c.stream[1].formula = r.is_material() ? t.counts : 0;
            c.stream[2].formula = r.is_material() ? t.locations : 0;
            c.stream[3].formula = r.is_material() ? t.values : 0;
            c.dict.formula = t.dictionary;
            dict_formula += t.dictionary;
            formula += r.is_material() ? t.total() : t.dictionary;
        }
        padding = file - header_index - stored_total;
    }
    static void add(Sizes& s, const ChunkInfo& c) { s.uncompressed += c.uncompressed_bytes; s.stored += c.stored_bytes; }
};

std::string fmt(const char* f, ...) __attribute__((format(printf, 1, 2)));
std::string fmt(const char* f, ...) {
    // Sized by a first vsnprintf: training metadata alone can be several KB (no fixed buffer).
    va_list a, b;
    va_start(a, f);
    va_copy(b, a);
    const int n = std::vsnprintf(nullptr, 0, f, a);
    va_end(a);
    std::string out(n > 0 ? size_t(n) : 0, '\0');
    if (n > 0) std::vsnprintf(&out[0], size_t(n) + 1, f, b);
    va_end(b);
    return out;
}
using ull = unsigned long long;

// Spec 11.1: the dictionary kind (6.3 separable, 6.9 joint angular), per channel when they differ.
std::string kind_line(const Reader& r, const Summary& sm) {
    const Shape s = r.is_material() ? r.material().shape() : r.ensemble().channels[0].ensemble.shape;
    if (sm.mixed) {
        std::string o = "dictionary kind: mixed per channel:";
        for (size_t i = 0; i < sm.ch.size(); ++i)
            o += fmt("%s %c %s", i ? "," : "", sm.ch[i].name,
                     sm.ch[i].joint_rank ? fmt("joint rank %u", sm.ch[i].joint_rank).c_str() : "separable");
        return o + fmt(" (nL x nV = %llu (light, view) pairs)\n", ull(uint64_t(s.nL) * s.nV));
    }
    if (!sm.joint_rank) return "dictionary kind: separable\n";
    return fmt("dictionary kind: joint, rank %u over nL x nV = %llu (light, view) pairs\n", sm.joint_rank, ull(uint64_t(s.nL) * s.nV));
}

std::string text(const Reader& r) {
    const Summary s(r);
    const FileHeader& h = r.header();
    std::string o = fmt("btfz %u.%u %s, %llu bytes, %zu chunks\n", h.major, h.minor, r.is_material() ? "material" : "ensemble",
                        ull(h.file_bytes), r.chunks().size());
    if (r.is_material()) {
        const Material& m = r.material();
        o += fmt("texels %u x %u, patch %u x %u, %u x %u = %u patches, tiles of %u x %u patches: %u x %u = %u tiles\n", m.width, m.height,
                 m.m1, m.m2, m.patches_x(), m.patches_y(), m.patch_count(), r.tile_patches_x(), r.tile_patches_y(), r.tiles_x(), r.tiles_y(),
                 r.tile_count());
        o += fmt("directions %zu light x %zu view, K = %u, interpolation nearest-two\n", m.lights.size(), m.views.size(), m.K);
        o += std::string("pre-processing: ") + (m.pre.log ? "log (epsilon " + json::num(m.pre.log_epsilon) + ")" : "no log") + ", " +
             (m.pre.yuv ? (m.pre.ratio_chroma ? "YUV, ratio chroma U/Y, V/Y" : "YUV") : "RGB") + ", " +
             (m.pre.normalize ? "per-angle normalisation" : "not normalised") +
             (m.pre.normalize ? fmt(" (%s, %llu bytes, %llu stored)", s.norm_half ? "NRMH f16 byte planes" : "NORM f32",
                                    ull(s.norm_table.uncompressed), ull(s.norm_table.stored))
                              : std::string()) + "\n";
        o += r.has_external_ensemble() ? "ensemble: external " + hash_hex(r.external_ensemble_hash()) + " (" + r.external_ensemble_name() + ")\n"
                                       : std::string("ensemble: embedded\n");
        o += kind_line(r, s);
        o += "writer: " + json::utf8_clean(m.writer) + "\nsettings: " + json::utf8_clean(m.settings) + "\n";
    } else {
        const Ensemble& e = r.ensemble().channels[0].ensemble;
        o += fmt("dictionaries %u x %u x %u x %u, K = %u, training metadata %zu bytes\n", e.shape.m1, e.shape.m2, e.shape.nL, e.shape.nV, e.K,
                 r.ensemble().training_json.size());
        o += kind_line(r, s);
    }
    o += "\nchannel  stream        uncompressed        stored       formula\n";
    for (const auto& c : s.ch) {
        o += fmt("%c tau %u epsilon %s, %llu coefficients\n", c.name, c.tau, json::num(c.epsilon).c_str(), ull(c.coefficients));
        if (r.is_material())
            for (int k = 0; k < 4; ++k)
                o += fmt("         %-12s %13llu %13llu %13llu\n", k == 3 && c.quantised ? "values LAYQ" : kStreamNames[k],
                         ull(c.stream[k].uncompressed), ull(c.stream[k].stored), ull(c.stream[k].formula));
        o += fmt("         %-12s %13llu %13llu %13llu\n", "dictionary", ull(c.dict.uncompressed), ull(c.dict.stored), ull(c.dict.formula));
    }
    o += fmt("\nstorage formula %llu bytes (dictionaries %llu)%s; file %llu bytes\n", ull(s.formula), ull(s.dict_formula),
             r.has_external_ensemble() ? ", dictionaries in the external ensemble" : "", ull(s.file));
    o += fmt("outside the formula: normalisation %llu, metadata %llu (direction tables %llu uncompressed), header + index %llu, padding %llu, other chunks %llu\n",
             ull(s.norm), ull(s.meta_rest), ull(s.directions), ull(s.header_index), ull(s.padding), ull(s.other));
    o += "\n   #  type  ch  tile        offset        stored  uncompressed  comp  checksum\n";
    for (size_t i = 0; i < r.chunks().size(); ++i) {
        const ChunkInfo& c = r.chunks()[i];
        o += fmt("%4zu  %s  %2s  %4s  %12llu  %12llu  %12llu  %4s  %08X\n", i, c.type_name().c_str(),
                 c.channel == kNoChannel ? "-" : std::to_string(c.channel).c_str(), c.tile == kNoTile ? "-" : std::to_string(c.tile).c_str(),
                 ull(c.offset), ull(c.stored_bytes), ull(c.uncompressed_bytes), c.compression == kCompressionZstd ? "zstd" : "none", c.checksum);
    }
    return o;
}

std::string sizes(const Sizes& s, bool formula) {
    std::string o = "{\"uncompressed_bytes\": " + std::to_string(s.uncompressed) + ", \"stored_bytes\": " + std::to_string(s.stored);
    if (formula) o += ", \"formula_bytes\": " + std::to_string(s.formula);
    return o + "}";
}

std::string json_of(const Reader& r) {
    const Summary s(r);
    const FileHeader& h = r.header();
    std::string o = "{\n  \"version\": \"" + std::to_string(h.major) + "." + std::to_string(h.minor) + "\",\n  \"kind\": \"" +
                    (r.is_material() ? "material" : "ensemble") + "\",\n  \"file_bytes\": " + std::to_string(s.file) + ",\n";
    o += fmt("  \"dictionary_kind\": \"%s\", \"joint_rank\": %u,\n", s.mixed ? "mixed" : s.joint_rank ? "joint" : "separable", s.joint_rank);
    if (r.is_material()) {
        const Material& m = r.material();
        o += fmt("  \"width\": %u, \"height\": %u, \"patch\": [%u, %u], \"patches\": %u,\n", m.width, m.height, m.m1, m.m2, m.patch_count());
        o += fmt("  \"lights\": %zu, \"views\": %zu, \"K\": %u, \"tile_patches\": [%u, %u], \"tiles\": [%u, %u], \"interpolation\": \"nearest-two\",\n",
                 m.lights.size(), m.views.size(), m.K, r.tile_patches_x(), r.tile_patches_y(), r.tiles_x(), r.tiles_y());
        o += std::string("  \"preprocess\": {\"log\": ") + (m.pre.log ? "true" : "false") + ", \"log_epsilon\": " + json::num(m.pre.log_epsilon) +
             ", \"yuv\": " + (m.pre.yuv ? "true" : "false") + ", \"normalize\": " + (m.pre.normalize ? "true" : "false") +
             ", \"ratio_chroma\": " + (m.pre.ratio_chroma ? "true" : "false") +
             (m.pre.normalize ? std::string(", \"norm_table\": {\"chunk\": \"") + (s.norm_half ? "NRMH\", \"encoding\": \"f16\"" : "NORM\", \"encoding\": \"f32\"") +
                                    ", \"uncompressed_bytes\": " + std::to_string(s.norm_table.uncompressed) +
                                    ", \"stored_bytes\": " + std::to_string(s.norm_table.stored) + "}"
                              : std::string()) + "},\n";
        o += r.has_external_ensemble() ? "  \"ensemble\": {\"embedded\": false, \"hash\": \"" + hash_hex(r.external_ensemble_hash()) +
                                             "\", \"name\": " + json::str(r.external_ensemble_name()) + "},\n"
                                       : std::string("  \"ensemble\": {\"embedded\": true, \"hash\": null, \"name\": null},\n");
        o += "  \"writer\": " + json::str(m.writer) + ", \"settings\": " + json::value_or_string(m.settings) + ",\n";
    } else {
        const Ensemble& e = r.ensemble().channels[0].ensemble;
        o += fmt("  \"shape\": [%u, %u, %u, %u], \"K\": %u, \"hash\": \"%s\", \"training_json\": %s,\n", e.shape.m1, e.shape.m2, e.shape.nL,
                 e.shape.nV, e.K, hash_hex(r.ensemble_hash()).c_str(), json::value_or_string(r.ensemble().training_json).c_str());
    }
    o += "  \"channels\": [";
    for (size_t i = 0; i < s.ch.size(); ++i) {
        const ChannelInfo& c = s.ch[i];
        o += std::string(i ? ",\n" : "\n") + "    {\"name\": \"" + c.name + "\", \"tau\": " + std::to_string(c.tau) + ", \"epsilon\": " +
             json::num(c.epsilon) + ", \"coefficients\": " + std::to_string(c.coefficients) + ", \"dictionary_kind\": \"" +
             (c.joint_rank ? "joint" : "separable") + "\", \"joint_rank\": " + std::to_string(c.joint_rank) + ",\n     ";
        if (r.is_material()) {
            // Only with LAYQ (spec 6.10), so files without it report as before.
            o += std::string(c.quantised ? "\"value_encoding\": \"quantised\", " : "") + "\"streams\": {";
            for (int k = 0; k < 4; ++k) o += std::string(k ? ", " : "") + "\"" + kStreamNames[k] + "\": " + sizes(c.stream[k], true);
            o += "},\n     ";
        }
        o += "\"dictionary\": " + sizes(c.dict, true) + "}";
    }
    o += "\n  ],\n";
    o += fmt("  \"dictionary_bytes\": %llu, \"formula_bytes\": %llu,\n", ull(s.dict_formula), ull(s.formula));
    o += fmt("  \"outside_formula\": {\"normalisation\": %llu, \"directions\": %llu, \"metadata\": %llu, \"header_index\": %llu, "
             "\"padding\": %llu, \"other_chunks\": %llu},\n",
             ull(s.norm), ull(s.directions), ull(s.meta_rest), ull(s.header_index), ull(s.padding), ull(s.other));
    o += "  \"chunks\": [";
    for (size_t i = 0; i < r.chunks().size(); ++i) {
        const ChunkInfo& c = r.chunks()[i];
        o += std::string(i ? ",\n" : "\n") +
             fmt("    {\"type\": \"%s\", \"channel\": %s, \"tile\": %s, \"offset\": %llu, \"stored_bytes\": %llu, \"uncompressed_bytes\": %llu, "
                 "\"compression\": \"%s\", \"checksum\": %u}",
                 c.type_name().c_str(), c.channel == kNoChannel ? "null" : std::to_string(c.channel).c_str(),
                 c.tile == kNoTile ? "null" : std::to_string(c.tile).c_str(), ull(c.offset), ull(c.stored_bytes), ull(c.uncompressed_bytes),
                 c.compression == kCompressionZstd ? "zstd" : "none", c.checksum);
    }
    o += "\n  ]\n}\n";
    return o;
}
}  // namespace

std::string info_text(const std::string& path, const ReadLimits& limits) { return text(*Reader::open_file(path, limits)); }
std::string info_json(const std::string& path, const ReadLimits& limits) { return json_of(*Reader::open_file(path, limits)); }
std::string info_text_memory(const uint8_t* data, size_t size, const ReadLimits& limits) { return text(*Reader::open_memory(data, size, limits)); }
std::string info_json_memory(const uint8_t* data, size_t size, const ReadLimits& limits) { return json_of(*Reader::open_memory(data, size, limits)); }

}  // namespace btfz
