// Material and ensemble writers: model -> chunk payloads (spec sections "META" .. "VALS", "EMET").
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include "btfz/atomic_file.hpp"
#include "btfz/container.hpp"
#include "btfz/half.hpp"
#include "btfz/reader.hpp"
#include "bytes.hpp"
#include "layered.hpp"
#include "material_writer.hpp"
#include "norm_half.hpp"
#include "quantised.hpp"
#include "tiling.hpp"

namespace btfz {
namespace {
using namespace layout;

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("btfz writer: " + what); }

bool valid_name(char c) { return c == 'Y' || c == 'U' || c == 'V' || c == 'R' || c == 'G' || c == 'B'; }

// Separable: four square modes; joint (spec 6.9): m1 x m1, m2 x m2 and (nL nV) x r, mode[3] empty.
void check_ensemble(const Ensemble& e, const Shape& s, uint32_t K, char name) {
    if (e.K != K || e.shape != s) bad(std::string("channel ") + name + ": ensemble K or shape differs from the material");
    if (uint64_t(e.joint_rank) > uint64_t(s.nL) * s.nV)
        bad(std::string("channel ") + name + ": joint rank " + std::to_string(e.joint_rank) + " exceeds nL*nV = " +
            std::to_string(uint64_t(s.nL) * s.nV));
    for (int j = 0; j < 4; ++j)
        if (e.mode[j].size() != uint64_t(K) * e.rows(j) * e.atoms(j))
            bad(std::string("channel ") + name + ": ensemble mode " + std::to_string(j + 1) + " has the wrong size");
}

// Spec 6.9: a joint ensemble is stored in DICJ, a separable one in DICT.
uint32_t dict_type(uint32_t joint_rank) { return joint_rank ? kDICJ : kDICT; }

// ranks: each channel's joint_rank (spec 6.9: the channel record's u32 at offset 12, v1.2).
std::vector<uint8_t> meta_payload(const Material& m, const WriteOptions& opt, const std::vector<uint32_t>& ranks) {
    bytes::Out o;
    o.u32(m.width); o.u32(m.height); o.u32(m.m1); o.u32(m.m2);
    o.u32(uint32_t(m.lights.size())); o.u32(uint32_t(m.views.size())); o.u32(m.K);
    o.u32(uint32_t(m.channels.size()));
    o.u32(opt.tile_patches_x); o.u32(opt.tile_patches_y);
    o.u32((m.pre.log ? uint32_t(kPreLog) : 0u) | (m.pre.yuv ? uint32_t(kPreYuv) : 0u) | (m.pre.normalize ? uint32_t(kPreNormalize) : 0u));
    o.f32(m.pre.log_epsilon);
    o.u32(kInterpNearestTwo);
    o.u32(opt.external_ensemble.empty() ? kEnsembleEmbedded : kEnsembleExternal);
    o.u32(0); o.u32(0);
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const auto& ch = m.channels[c];
        o.u8(uint8_t(ch.name)); o.u8(uint8_t(ch.error_model)); o.u8(ch.encoded_with_fp16 ? 1 : 0); o.u8(0);
        o.u32(ch.tau); o.f32(ch.epsilon); o.u32(ranks[c]);
    }
    for (const auto& d : m.lights) { o.f32(d.theta); o.f32(d.phi); }
    for (const auto& d : m.views) { o.f32(d.theta); o.f32(d.phi); }
    o.u32(uint32_t(m.writer.size())); o.raw(m.writer.data(), m.writer.size());
    o.u32(uint32_t(m.settings.size())); o.raw(m.settings.data(), m.settings.size());
    return std::move(o.b);
}

std::vector<uint8_t> dict_payload(const Ensemble& e) {
    bytes::Out o;
    o.b.reserve(size_t(e.element_count() * 2));
    for (int j = 0; j < e.mode_count(); ++j)
        for (float f : e.mode[j]) o.u16(float_to_half(f));
    return std::move(o.b);
}

// Spec 6.12: h = f16 of mean[0..A-1] then stddev[0..A-1]; all high bytes of h, then all low bytes.
std::vector<uint8_t> nrmh_payload(const Preprocess& pre) {
    const size_t A = pre.mean.size();
    std::vector<uint8_t> out(4 * A);
    for (size_t i = 0; i < 2 * A; ++i) {
        const uint16_t h = float_to_half(i < A ? pre.mean[i] : pre.stddev[i - A]);
        out[i] = uint8_t(h >> 8);
        out[2 * A + i] = uint8_t(h & 0xFF);
    }
    return out;
}

std::vector<uint8_t> ensr_payload(const Hash256& h, const std::string& name) {
    bytes::Out o;
    o.raw(h.data(), h.size());
    o.u32(uint32_t(name.size()));
    o.raw(name.data(), name.size());
    return std::move(o.b);
}

std::string base_name(const std::string& path) {
    const size_t s = path.find_last_of("/\\");
    return s == std::string::npos ? path : path.substr(s + 1);
}

// The referenced ensemble must be exactly what the material was encoded with.
void check_external(const Material& m, const EnsembleSet& e) {
    for (const auto& ch : m.channels) {
        const EnsembleChannel* found = nullptr;
        for (const auto& ec : e.channels)
            if (ec.name == ch.name) found = &ec;
        if (!found) bad(std::string("external ensemble has no channel ") + ch.name);
        if (found->ensemble.K != m.K || found->ensemble.shape != m.shape())
            bad(std::string("external ensemble channel ") + ch.name + " has another K or shape");
        if ((ch.ensemble.joint_rank || !ch.ensemble.mode[0].empty()) && ch.ensemble.joint_rank != found->ensemble.joint_rank)
            bad(std::string("channel ") + ch.name + ": joint rank " + std::to_string(ch.ensemble.joint_rank) +
                " differs from the external ensemble's " + std::to_string(found->ensemble.joint_rank));
        if (!ch.ensemble.mode[0].empty()) {
            check_ensemble(ch.ensemble, m.shape(), m.K, ch.name);
            for (int j = 0; j < ch.ensemble.mode_count(); ++j)
                for (size_t i = 0; i < ch.ensemble.mode[j].size(); ++i)
                    if (float_to_half(ch.ensemble.mode[j][i]) != float_to_half(found->ensemble.mode[j][i]))
                        bad(std::string("channel ") + ch.name + ": dictionaries differ from the external ensemble");
        }
    }
}
}  // namespace


namespace detail {

void writer_error(const std::string& what) { bad(what); }

bool any_joint(const std::vector<uint32_t>& ranks) {
    return std::any_of(ranks.begin(), ranks.end(), [](uint32_t r) { return r != 0; });
}

uint16_t material_minor(const WriteOptions& opt, const std::vector<uint32_t>& ranks, bool ratio_chroma, bool normalize) {
    if (normalize && opt.norm_table == NormTable::F16) return kVersionMinorNormHalf;  // spec 6.12: NRMH needs 1.4
    if (ratio_chroma) return kVersionMinorChroma;      // spec 6.11: CHRM needs 1.3
    if (opt.value_drop_bits) return kVersionMinorQuantised;  // spec 6.10: LAYQ needs 1.3 (which covers 1.1 and 1.2)
    return any_joint(ranks) ? kVersionMinorJoint : opt.streams == StreamEncoding::Layered ? kVersionMinorLayered : kVersionMinor;
}

uint64_t core_size(const Shape& s, uint32_t joint_rank) {
    return joint_rank ? uint64_t(s.m1) * s.m2 * joint_rank : s.size();
}

// Everything the spec requires of a material that a writer can know; the reader checks it again.
void check_material_header(const Material& m, const WriteOptions& opt) {
    if (!m.width || !m.height || !m.m1 || !m.m2) bad("width, height and patch size must be positive");
    if (m.lights.empty() || m.views.empty()) bad("direction tables must not be empty");
    const Shape s = m.shape();
    if (s.size() >= kMaxShapeSize) bad("m1*m2*nL*nV must be < 2^24 (three-byte locations)");
    if (m.K == 0 || m.K > kMaxK) bad("K must be 1..256");
    if (m.channels.empty() || m.channels.size() > kMaxChannels) bad("1..3 channels");
    if (opt.tile_patches_x == 0 || opt.tile_patches_y == 0) bad("tile size must be positive");
    if (opt.value_drop_bits > kLayqMaxDrop)
        bad("value_drop_bits " + std::to_string(opt.value_drop_bits) + " is not 0 (exact f16) or 1..10 (spec 6.10)");
    if (opt.value_drop_bits && opt.streams != StreamEncoding::Layered)
        bad("quantised values (value_drop_bits " + std::to_string(opt.value_drop_bits) +
            ", spec 6.10) need the layered stream encoding, not plain");
    if (m.pre.normalize && (m.pre.mean.size() != uint64_t(s.nL) * s.nV || m.pre.stddev.size() != uint64_t(s.nL) * s.nV))
        bad("normalisation needs nL*nV means and standard deviations");
    if (m.pre.normalize && opt.norm_table == NormTable::F16) {
        const std::string why = norm_table_f16_problem(m.pre);
        if (!why.empty()) bad(why);
    }
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        if (!valid_name(ch.name)) bad("channel names are Y, U, V, R, G or B");
        for (size_t d = 0; d < c; ++d)
            if (m.channels[d].name == ch.name) bad("channel names must be distinct");
        if (ch.tau > kMaxTau || ch.tau > s.size()) bad("tau must be <= 65535 and <= m1*m2*nL*nV");
        if (opt.external_ensemble.empty()) {
            check_ensemble(ch.ensemble, s, m.K, ch.name);
            // Each channel has its own kind (spec 6.9): the channel record's joint_rank.
            if (ch.tau > ch.ensemble.core_size()) bad("tau must be <= m1*m2*r for joint dictionaries of rank r");
        }
    }
}

void check_material_streams(const Material& m, const std::vector<uint32_t>& ranks) {
    const uint32_t P = m.patch_count();
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        const uint64_t core = core_size(m.shape(), c < ranks.size() ? ranks[c] : 0);
        if (ch.membership.size() != P || ch.counts.size() != P) bad("membership and counts need one entry per patch");
        uint64_t n = 0;
        for (uint32_t p = 0; p < P; ++p) {
            if (ch.membership[p] >= m.K) bad("membership must be < K");
            if (ch.counts[p] > ch.tau) bad("a count exceeds tau");
            n += ch.counts[p];
        }
        if (ch.locations.size() != n || ch.values.size() != n) bad("locations and values need sum(counts) entries");
        for (uint32_t l : ch.locations)
            if (l >= core)
                bad(std::string("channel ") + ch.name +
                    (ranks[c] ? ": a location is >= m1*m2*r (joint dictionaries)" : ": a location is >= m1*m2*nL*nV"));
    }
}

std::vector<RawChunk> header_chunks(const Material& m, const WriteOptions& opt, std::vector<uint32_t>* ranks_out) {
    std::vector<RawChunk> out;
    // Each channel's dictionary kind (spec 6.9): its embedded ensemble's, or the external file's
    // channel of the same name.
    std::vector<uint32_t> ranks;
    for (const auto& ch : m.channels) ranks.push_back(ch.ensemble.joint_rank);
    EnsembleSet ext;
    if (!opt.external_ensemble.empty()) {
        ext = read_ensemble(opt.external_ensemble);
        check_external(m, ext);
        for (size_t c = 0; c < m.channels.size(); ++c) {
            for (const auto& ec : ext.channels)
                if (ec.name == m.channels[c].name) ranks[c] = ec.ensemble.joint_rank;
            if (m.channels[c].tau > core_size(m.shape(), ranks[c]))
                bad(std::string("channel ") + m.channels[c].name + ": tau must be <= m1*m2*r for joint dictionaries of rank r");
        }
    }
    if (ranks_out) *ranks_out = ranks;
    out.push_back({kMETA, kNoChannel, kNoTile, meta_payload(m, opt, ranks), true});
    if (m.pre.ratio_chroma) {  // spec 6.11
        if (!m.pre.yuv) bad("the ratio-chroma working space needs the YUV transform");
        if (!(std::isfinite(m.pre.log_epsilon) && m.pre.log_epsilon > 0))
            bad("the ratio-chroma working space needs log_epsilon finite and > 0");
        bytes::Out o;
        o.u32(kChrmRatio);
        o.u32(0);
        out.push_back({kCHRM, kNoChannel, kNoTile, std::move(o.b), true});
    }
    if (m.pre.normalize && opt.norm_table == NormTable::F16) {  // spec 6.12 (v1.4)
        out.push_back({kNRMH, kNoChannel, kNoTile, nrmh_payload(m.pre), true});
    } else if (m.pre.normalize) {
        bytes::Out o;
        for (float f : m.pre.mean) o.f32(f);
        for (float f : m.pre.stddev) o.f32(f);
        out.push_back({kNORM, kNoChannel, kNoTile, std::move(o.b), true});
    }
    if (opt.external_ensemble.empty()) {
        for (size_t c = 0; c < m.channels.size(); ++c)
            out.push_back({dict_type(ranks[c]), uint8_t(c), kNoTile, dict_payload(m.channels[c].ensemble), true});
    } else {
        out.push_back({kENSR, kNoChannel, kNoTile,
                       ensr_payload(ensemble_file_hash(opt.external_ensemble), base_name(opt.external_ensemble)), true});
    }
    return out;
}

std::vector<RawChunk> extra_chunks(const Material& m) {
    std::vector<RawChunk> out;
    for (const ExtraChunk& x : m.extra_chunks) {
        const uint32_t type = fourcc(x.type[0], x.type[1], x.type[2], x.type[3]);
        bool letters = true;
        for (char ch : x.type) letters &= (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z');
        if (!letters || !(x.type[0] >= 'a' && x.type[0] <= 'z')) bad("extra chunks must have a skippable type (four letters, first lower case)");
        if (type == ktrai && (x.channel != kNoChannel || x.tile != kNoTile)) bad("a trai chunk has no channel or tile");
        out.push_back({type, x.channel, x.tile, x.payload, true});
    }
    return out;
}

uint16_t quantise_patch(unsigned d, uint32_t count, const uint32_t* loc, const uint16_t* val, std::vector<uint32_t>& out_loc,
                        std::vector<uint16_t>& out_val, std::vector<uint8_t>& out_code) {
    out_loc.clear();
    out_val.clear();
    out_code.clear();
    uint16_t scale = 0;
    for (uint32_t i = 0; i < count; ++i) scale = std::max<uint16_t>(scale, val[i] & 0x7fff);
    if (scale == 0) return 0;
    for (uint32_t i = 0; i < count; ++i) {
        const int c = quantised::encode(scale, d, val[i]);
        if (c < 0) continue;
        out_loc.push_back(loc[i]);
        out_val.push_back(uint16_t(quantised::decode(scale, d, uint8_t(c))));
        out_code.push_back(uint8_t(c));
    }
    return scale;  // the largest magnitude has k = 0: always kept
}

void TileEncoder::patch(uint8_t membership, uint16_t count, const uint32_t* loc, const uint16_t* val) {
    memb_.u8(membership);
    uint16_t scale = 0;
    if (drop_) {
        // Spec 6.10: quantise first (ties appear), then the canonical order, then the layers.
        scale = quantise_patch(drop_, count, loc, val, qloc_, qval_, qcode_);
        count = uint16_t(qloc_.size());
        loc = qloc_.data();
        val = qval_.data();
        if (count) scales_.u16(scale);
    }
    cnts_.u16(count);
    // Decreasing |value| (spec "Progressive order"); stable, so ties keep the encoder's order.
    order_.resize(count);
    std::iota(order_.begin(), order_.end(), 0u);
    if (!layered_) {
        std::stable_sort(order_.begin(), order_.end(), [&](uint32_t a, uint32_t b) {
            return (val[a] & 0x7fff) > (val[b] & 0x7fff);
        });
        for (uint32_t i : order_) {
            const size_t n = locs_.grow(3);
            bytes::set_u24(&locs_.b[n], loc[i]);
            vals_.u16(val[i]);
        }
        return;
    }
    // Spec 6.8: the canonical order (ties by location) cut into layers, each layer by ascending
    // location, locations as deltas from the previous one of the layer.
    std::sort(order_.begin(), order_.end(),
              [&](uint32_t a, uint32_t b) { return layered::canonical_before(val[a], loc[a], val[b], loc[b]); });
    for (uint64_t s = 0; s < order_.size(); s = layered::next_boundary(s)) {
        const uint64_t e = std::min<uint64_t>(layered::next_boundary(s), order_.size());
        std::sort(order_.begin() + long(s), order_.begin() + long(e), [&](uint32_t a, uint32_t b) { return loc[a] < loc[b]; });
        uint32_t prev = 0;
        for (uint64_t q = s; q < e; ++q) {
            const uint32_t l = loc[order_[q]];
            const size_t n = locs_.grow(3);
            bytes::set_u24(&locs_.b[n], l - prev);
            prev = l;
            if (drop_) codes_.u8(qcode_[order_[q]]);
            else vals_.u16(val[order_[q]]);
        }
    }
}

void TileEncoder::emit(uint8_t c, uint32_t t, std::vector<RawChunk>& out) {
    out.push_back({kMEMB, c, t, std::move(memb_.b), true});
    out.push_back({kCNTS, c, t, std::move(cnts_.b), true});
    if (layered_) {
        std::vector<uint8_t> planes;
        layered::to_planes(locs_.b, 3, planes);
        out.push_back({kLAYL, c, t, std::move(planes), true});
        if (drop_) {
            // Spec 6.10: u8 drop_bits, u8[3] reserved, the scales of the patches with a count > 0, the codes.
            bytes::Out q;
            q.b.reserve(kLayqHeaderBytes + scales_.b.size() + codes_.b.size());
            q.u8(uint8_t(drop_)); q.u8(0); q.u8(0); q.u8(0);
            q.raw(scales_.b.data(), scales_.b.size());
            q.raw(codes_.b.data(), codes_.b.size());
            out.push_back({kLAYQ, c, t, std::move(q.b), true});
        } else {
            planes.clear();
            layered::to_planes(vals_.b, 2, planes);
            out.push_back({kLAYV, c, t, std::move(planes), true});
        }
    } else {
        out.push_back({kLOCS, c, t, std::move(locs_.b), true});
        out.push_back({kVALS, c, t, std::move(vals_.b), true});
    }
    memb_.b.clear();
    cnts_.b.clear();
    locs_.b.clear();
    vals_.b.clear();
    scales_.b.clear();
    codes_.b.clear();
}

// The chunks of tile t of a whole material (checked already).
void material_tile_chunks(const Material& m, const Tiling& tiling, const std::vector<std::vector<uint64_t>>& first,
                          const WriteOptions& opt, uint32_t t, std::vector<RawChunk>& out) {
    const std::vector<uint32_t> patches = tiling.patches(t);
    TileEncoder enc(opt.streams == StreamEncoding::Layered, opt.value_drop_bits);
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        for (uint32_t p : patches)
            enc.patch(ch.membership[p], ch.counts[p], ch.locations.data() + first[c][p], ch.values.data() + first[c][p]);
        enc.emit(uint8_t(c), t, out);
    }
}

// First coefficient of each patch, per channel.
std::vector<std::vector<uint64_t>> first_coefficients(const Material& m) {
    std::vector<std::vector<uint64_t>> first(m.channels.size());
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const auto& counts = m.channels[c].counts;
        first[c].resize(counts.size() + 1, 0);
        for (size_t p = 0; p < counts.size(); ++p) first[c][p + 1] = first[c][p] + counts[p];
    }
    return first;
}

}  // namespace detail

std::vector<RawChunk> material_chunks(const Material& m, const WriteOptions& opt) {
    detail::check_material_header(m, opt);
    std::vector<uint32_t> ranks;
    std::vector<RawChunk> out = detail::header_chunks(m, opt, &ranks);
    detail::check_material_streams(m, ranks);
    const Tiling tiling = detail::material_tiling(m, opt);
    const auto first = detail::first_coefficients(m);
    for (uint32_t t = 0; t < tiling.count(); ++t)
        detail::material_tile_chunks(m, tiling, first, opt, t, out);
    for (RawChunk& x : detail::extra_chunks(m)) out.push_back(std::move(x));
    return out;
}

Material quantise_values(const Material& m, unsigned d) {
    if (d > kLayqMaxDrop) bad("value_drop_bits " + std::to_string(d) + " is not 0 (exact f16) or 1..10 (spec 6.10)");
    if (d == 0) return m;
    Material out = m;
    std::vector<uint32_t> loc, order;
    std::vector<uint16_t> val;
    std::vector<uint8_t> code;
    for (SparseChannel& ch : out.channels) {
        if (ch.locations.size() != ch.values.size()) bad("locations and values need sum(counts) entries");
        const SparseChannel src = ch;
        ch.locations.clear();
        ch.values.clear();
        uint64_t first = 0;
        for (size_t p = 0; p < src.counts.size(); ++p) {
            const uint32_t n = src.counts[p];
            if (first + n > src.locations.size()) bad("locations and values need sum(counts) entries");
            detail::quantise_patch(d, n, src.locations.data() + first, src.values.data() + first, loc, val, code);
            first += n;
            order.resize(loc.size());
            std::iota(order.begin(), order.end(), 0u);
            std::sort(order.begin(), order.end(),
                      [&](uint32_t a, uint32_t b) { return layered::canonical_before(val[a], loc[a], val[b], loc[b]); });
            for (uint32_t i : order) {
                ch.locations.push_back(loc[i]);
                ch.values.push_back(val[i]);
            }
            ch.counts[p] = uint16_t(loc.size());
        }
    }
    return out;
}

Material canonical_order(const Material& m) {
    Material out = m;
    std::vector<uint32_t> order;
    for (SparseChannel& ch : out.channels) {
        if (ch.locations.size() != ch.values.size()) bad("locations and values need sum(counts) entries");
        const SparseChannel& src = m.channels[size_t(&ch - out.channels.data())];
        uint64_t first = 0;
        for (uint16_t n : src.counts) {
            if (first + n > src.locations.size()) bad("locations and values need sum(counts) entries");
            const uint32_t* loc = src.locations.data() + first;
            const uint16_t* val = src.values.data() + first;
            order.resize(n);
            std::iota(order.begin(), order.end(), 0u);
            std::sort(order.begin(), order.end(),
                      [&](uint32_t a, uint32_t b) { return layered::canonical_before(val[a], loc[a], val[b], loc[b]); });
            for (uint32_t i = 0; i < n; ++i) {
                ch.locations[first + i] = loc[order[i]];
                ch.values[first + i] = val[order[i]];
            }
            first += n;
        }
    }
    return out;
}

std::string norm_table_f16_problem(const Preprocess& pre) {
    // Spec 6.12, issue 6005: means finite, standard deviations finite and > 0, after rounding.
    for (int t = 0; t < 2; ++t) {
        const std::vector<float>& v = t ? pre.stddev : pre.mean;
        for (size_t j = 0; j < v.size(); ++j) {
            const uint16_t h = float_to_half(v[j]);
            const bool ok = t ? detail::nrmh_stddev_ok(h) : detail::nrmh_mean_ok(h);
            if (!ok) {
                char x[32];
                std::snprintf(x, sizeof x, "%g", double(v[j]));
                return std::string("the f16 normalisation table (NRMH, spec 6.12) cannot hold ") + (t ? "stddev[" : "mean[") +
                       std::to_string(j) + "] = " + x + ": it rounds to " +
                       ((h & 0x7FFF) > 0x7C00 ? "NaN" : (h & 0x7FFF) == 0x7C00 ? ((h & 0x8000) ? "-Inf" : "Inf")
                        : (h & 0x7FFF) == 0 ? "0" : "a negative value") +
                       (t ? " (f16 holds standard deviations from 2^-24 to 65504)" : " (f16 holds |mean| up to 65504)") +
                       "; store it as NORM (f32)";
            }
        }
    }
    return "";
}

Preprocess norm_table_f16(const Preprocess& pre) {
    const std::string why = norm_table_f16_problem(pre);
    if (!why.empty()) bad(why);
    Preprocess out = pre;
    for (float& f : out.mean) f = half_to_float(float_to_half(f));
    for (float& f : out.stddev) f = half_to_float(float_to_half(f));
    return out;
}

std::vector<RawChunk> ensemble_chunks(const EnsembleSet& e) {
    if (e.channels.empty() || e.channels.size() > kMaxChannels) bad("an ensemble file holds 1..3 channels");
    const Ensemble& first = e.channels[0].ensemble;
    if (first.K == 0 || first.K > kMaxK) bad("K must be 1..256");
    if (first.shape.size() == 0 || first.shape.size() >= kMaxShapeSize) bad("m1*m2*nL*nV must be 1..2^24-1");
    bytes::Out o;
    o.u32(first.shape.m1); o.u32(first.shape.m2); o.u32(first.shape.nL); o.u32(first.shape.nV);
    o.u32(first.K); o.u32(uint32_t(e.channels.size())); o.u32(0); o.u32(0);
    for (size_t c = 0; c < e.channels.size(); ++c) {
        const auto& ch = e.channels[c];
        if (!valid_name(ch.name)) bad("channel names are Y, U, V, R, G or B");
        for (size_t d = 0; d < c; ++d)
            if (e.channels[d].name == ch.name) bad("channel names must be distinct");
        check_ensemble(ch.ensemble, first.shape, first.K, ch.name);
        // The reader checks EMET's tau as META's (spec 7.1, 6.1): <= 65535 and <= the core size.
        if (ch.tau > kMaxTau || ch.tau > ch.ensemble.core_size())
            bad(std::string("channel ") + ch.name + ": tau must be <= 65535 and <= " +
                (ch.ensemble.joint() ? "m1*m2*r (joint dictionaries)" : "m1*m2*nL*nV"));
        o.u8(uint8_t(ch.name)); o.u8(0); o.u8(0); o.u8(0);
        o.u32(ch.tau); o.f32(ch.epsilon); o.u32(ch.ensemble.joint_rank);  // spec 6.9: the channel's kind
    }
    std::vector<RawChunk> out;
    out.push_back({kEMET, kNoChannel, kNoTile, std::move(o.b), true});
    for (size_t c = 0; c < e.channels.size(); ++c)
        out.push_back({dict_type(e.channels[c].ensemble.joint_rank), uint8_t(c), kNoTile, dict_payload(e.channels[c].ensemble), true});
    if (!e.training_json.empty())
        out.push_back({ktrai, kNoChannel, kNoTile, std::vector<uint8_t>(e.training_json.begin(), e.training_json.end()), true});
    return out;
}

std::vector<uint8_t> write_ensemble_memory(const EnsembleSet& e, const WriteOptions& opt) {
    const bool joint = std::any_of(e.channels.begin(), e.channels.end(), [](const EnsembleChannel& c) { return c.ensemble.joint(); });
    return assemble(ensemble_chunks(e), AssembleOptions{kKindEnsemble, joint ? kVersionMinorJoint : kVersionMinor, opt.compress, opt.zstd_level});
}
void write_ensemble(const std::string& path, const EnsembleSet& e, const WriteOptions& opt) {
    write_file_atomic(path, write_ensemble_memory(e, opt));
}

}  // namespace btfz
