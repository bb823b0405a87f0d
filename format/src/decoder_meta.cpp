// The checking reader: material metadata (META, spec 6.1), normalisation (NORM, 6.2, or NRMH, 6.12), ensemble
// metadata (EMET, 7.1) and training metadata (trai, 7.2); one parser for the channel records of
// META and EMET.
#include "decoder_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "btfz/half.hpp"

#include "json.hpp"
#include "norm_half.hpp"

namespace btfz {
using namespace decoding;

namespace decoding {
ChannelRecord parse_channel_record(const uint8_t* p, uint64_t o, uint32_t c, RecordOf kind, const std::string& earlier,
                                   const Shape& shape, uint16_t minor, bool newer_minor, const RecordFail& fail) {
    const uint8_t* r = p + o;
    ChannelRecord out;
    out.name = char(r[channel::name]);
    if (!valid_name(r[channel::name]))
        fail(issue::kMetaChannels, Severity::Fatal, o + channel::name, "channel " + num(c) + " name is not Y, U, V, R, G or B");
    if (earlier.find(out.name) != std::string::npos)
        fail(issue::kMetaChannels, Severity::Fatal, o + channel::name, std::string("channel ") + out.name + " appears twice");
    if (kind == RecordOf::Meta) {
        out.error_model = r[channel::error_model];
        if (out.error_model > uint8_t(ErrorModel::Gram))
            fail(issue::kMetaReserved, Severity::Error, o + channel::error_model, "error model " + num(out.error_model) + " is not defined");
    }
    if (!newer_minor) {
        // META: flags bits other than fp16 are reserved; EMET: error_model and flags are reserved too.
        const bool reserved = kind == RecordOf::Meta ? (r[channel::flags] & ~uint32_t(kChannelFp16)) != 0
                                                     : (r[channel::error_model] | r[channel::flags]) != 0;
        const bool joint_field = minor >= kVersionMinorJoint;  // below 1.2 offset 12 is reserved
        const bool rank_set = !joint_field && u32(r + channel::joint_rank);
        if (reserved || r[channel::reserved_byte] || rank_set)
            fail(issue::kMetaReserved, Severity::Error,
                 o + (reserved || r[channel::reserved_byte] ? (kind == RecordOf::Meta ? channel::flags : channel::error_model)
                                                            : channel::joint_rank),
                 rank_set ? "reserved channel field at offset 12 is not 0 (it is the channel's joint_rank from minor version 2)"
                          : "reserved channel fields are not 0");
    }
    if (kind == RecordOf::Meta) out.fp16 = r[channel::flags] & kChannelFp16;
    const uint64_t pairs = uint64_t(shape.nL) * shape.nV;
    if (minor >= kVersionMinorJoint) {
        out.joint_rank = u32(r + channel::joint_rank);
        if (out.joint_rank > pairs)
            fail(issue::kJointRank, Severity::Fatal, o + channel::joint_rank,
                 "channel " + num(c) + " joint rank " + num(out.joint_rank) + " out of range: must be <= nL*nV = " + num(pairs));
    }
    const bool joint = out.joint_rank != 0;
    const uint64_t core_size = joint ? uint64_t(shape.m1) * shape.m2 * out.joint_rank : shape.size();
    out.tau = u32(r + channel::tau);
    if (out.tau > kMaxTau || out.tau > core_size)
        fail(issue::kMetaTau, Severity::Error, o + channel::tau,
             "tau = " + num(out.tau) + (joint ? ", must be <= 65535 and <= m1*m2*r = " + num(core_size) + " (joint dictionaries)"
                                              : std::string(", must be <= 65535 and <= m1*m2*nL*nV")));
    out.epsilon = f32(r + channel::epsilon);
    if (!(std::isfinite(out.epsilon) && out.epsilon >= 0))
        fail(issue::kMetaEpsilon, Severity::Error, o + channel::epsilon, "epsilon must be finite and >= 0");
    return out;
}

}  // namespace decoding

void Decoder::parse_meta() {
    const std::vector<size_t> metas = of_type(kMETA);
    if (metas.size() != 1)
        rep.add(issue::kMetaCount, Severity::Fatal, "META", -1, metas.empty() ? "no META chunk" : num(metas.size()) + " META chunks, expected 1");
    const size_t mi = metas[0];
    const ChunkInfo& mc = chunks[mi];
    if (mc.uncompressed_bytes > kMetaMaxBytes || mc.uncompressed_bytes < kMetaFixedBytes)
        rep.add(issue::kMetaSize, Severity::Fatal, "META", int64_t(mc.entry_offset + entry::uncompressed_bytes),
                "META is " + num(mc.uncompressed_bytes) + " bytes, expected 64 to 16 MiB");
    std::vector<uint8_t> b;
    if (!load(mi, mc.uncompressed_bytes, issue::kMetaSize, Severity::Fatal, "", b)) throw Stop{};
    const uint8_t* p = b.data();
    auto fail = [&](int id, Severity s, uint64_t pos, const std::string& msg) { rep.add(id, s, "META", at(mi, pos), msg + where(mi, pos)); };
    Material& m = mat;
    m.width = u32(p + meta::width);
    m.height = u32(p + meta::height);
    m.m1 = u32(p + meta::m1);
    m.m2 = u32(p + meta::m2);
    const uint32_t nL = u32(p + meta::nL), nV = u32(p + meta::nV);
    m.K = u32(p + meta::K);
    const uint32_t C = u32(p + meta::channel_count);
    const uint32_t tx = u32(p + meta::tile_patches_x), ty = u32(p + meta::tile_patches_y);
    const char* names[] = {"width", "height", "m1", "m2", "nL", "nV", "K"};
    for (uint32_t f = 0; f < 7; ++f)
        if (u32(p + 4 * f) == 0) fail(issue::kMetaDimensions, Severity::Fatal, 4 * f, std::string(names[f]) + " is 0");
    const uint64_t shape_size = uint64_t(m.m1) * m.m2 * nL * nV;
    if (shape_size >= kMaxShapeSize)
        fail(issue::kMetaDimensions, Severity::Fatal, meta::m1, "m1*m2*nL*nV = " + num(shape_size) + ", must be < 2^24 (three-byte locations)");
    if (m.K > kMaxK) fail(issue::kMetaDimensions, Severity::Fatal, meta::K, "K = " + num(m.K) + ", at most 256 (one-byte membership)");
    const uint64_t patches = uint64_t((uint64_t(m.width) + m.m1 - 1) / m.m1) * ((uint64_t(m.height) + m.m2 - 1) / m.m2);
    if (patches > 0xFFFFFFFFull) fail(issue::kMetaDimensions, Severity::Fatal, meta::width, num(patches) + " patches, at most 2^32-1");
    if (tx == 0 || ty == 0) fail(issue::kMetaDimensions, Severity::Fatal, tx == 0 ? meta::tile_patches_x : meta::tile_patches_y, "tile size is 0");
    if (C == 0 || C > kMaxChannels) fail(issue::kMetaChannels, Severity::Fatal, meta::channel_count, num(C) + " channels, expected 1 to 3");
    const uint64_t fixed = kMetaFixedBytes + uint64_t(kMetaChannelBytes) * C + 8ull * (uint64_t(nL) + nV);
    if (b.size() < fixed + 8)
        fail(issue::kMetaSize, Severity::Fatal, 0, "META is " + num(b.size()) + " bytes, its channels and directions need " + num(fixed + 8));
    const uint32_t wl = u32(p + fixed);
    if (b.size() < fixed + 8 + uint64_t(wl))
        fail(issue::kMetaSize, Severity::Fatal, fixed, "writer text of " + num(wl) + " bytes runs past the end of META");
    const uint32_t sl = u32(p + fixed + 4 + wl);
    if (b.size() != fixed + 8 + uint64_t(wl) + sl)
        fail(issue::kMetaSize, Severity::Fatal, fixed + 4 + wl,
             "META is " + num(b.size()) + " bytes, its fields give " + num(fixed + 8 + uint64_t(wl) + sl));
    const uint32_t pre = u32(p + meta::preprocess);
    if ((pre & ~uint32_t(kPreKnown)) && !newer_minor) fail(issue::kMetaReserved, Severity::Error, meta::preprocess, "reserved pre-processing bits set");
    m.pre.log = pre & kPreLog;
    m.pre.yuv = pre & kPreYuv;
    m.pre.normalize = pre & kPreNormalize;
    m.pre.log_epsilon = f32(p + meta::log_epsilon);
    if (m.pre.log && !(std::isfinite(m.pre.log_epsilon) && m.pre.log_epsilon > 0))
        fail(issue::kMetaEpsilon, Severity::Error, meta::log_epsilon, "log epsilon must be finite and > 0");
    const uint32_t interp = u32(p + meta::interpolation);
    if (interp != kInterpNearestTwo)
        fail(issue::kMetaInterpolation, Severity::Error, meta::interpolation, "interpolation scheme " + num(interp) + ", expected 0 (nearest two)");
    const uint32_t source = u32(p + meta::ensemble_source);
    if (source > kEnsembleExternal)
        fail(issue::kMetaEnsembleSource, Severity::Fatal, meta::ensemble_source, "ensemble source " + num(source) + ", expected 0 or 1");
    external = source == kEnsembleExternal;
    // Offsets 56 and 60 are reserved in every version (1.2's joint_rank is per channel, spec 6.9).
    if (!newer_minor && (u32(p + meta::reserved0) || u32(p + meta::reserved)))
        fail(issue::kMetaReserved, Severity::Error, u32(p + meta::reserved0) ? meta::reserved0 : meta::reserved, "reserved META fields are not 0");
    const Shape mshape{m.m1, m.m2, nL, nV};
    joint_ranks.assign(C, 0);
    m.channels.resize(C);
    std::string earlier;
    for (uint32_t c = 0; c < C; ++c) {
        const ChannelRecord r = parse_channel_record(p, kMetaFixedBytes + uint64_t(kMetaChannelBytes) * c, c, RecordOf::Meta,
                                                     earlier, mshape, hdr.minor, newer_minor, fail);
        joint_ranks[c] = r.joint_rank;
        SparseChannel& ch = m.channels[c];
        ch.name = r.name;
        ch.error_model = ErrorModel(r.error_model);
        ch.encoded_with_fp16 = r.fp16;
        ch.tau = r.tau;
        ch.epsilon = r.epsilon;
        earlier += r.name;
    }
    uint64_t o = kMetaFixedBytes + uint64_t(kMetaChannelBytes) * C;
    bool dir_bad = false;
    for (int table = 0; table < 2; ++table) {
        std::vector<Direction>& dirs = table ? m.views : m.lights;
        dirs.resize(table ? nV : nL);
        for (auto& d : dirs) {
            d.theta = f32(p + o);
            d.phi = f32(p + o + 4);
            const bool ok = std::isfinite(d.theta) && d.theta >= 0 && d.theta <= 1.5707964f && std::isfinite(d.phi) &&
                            std::fabs(d.phi) <= 6.2831854f;
            if (!ok && !dir_bad) {
                fail(issue::kMetaDirections, Severity::Error, o, std::string(table ? "view" : "light") +
                     " direction outside the hemisphere (theta in [0, pi/2], |phi| <= 2 pi)");
                dir_bad = true;
            }
            o += 8;
        }
    }
    m.writer.assign(reinterpret_cast<const char*>(p + o + 4), wl);
    m.settings.assign(reinterpret_cast<const char*>(p + o + 8 + wl), sl);
    if (!valid_utf8(m.writer) || !valid_utf8(m.settings))
        fail(issue::kMetaText, Severity::Warning, o, "writer or settings text is not valid UTF-8");
    tiling = Tiling{m.patches_x(), m.patches_y(), tx, ty};
    for (uint32_t c = 0; c < C; ++c) {
        Ensemble& e = m.channels[c].ensemble;
        e.K = m.K;
        e.shape = m.shape();
        e.joint_rank = joint_ranks[c];
    }
}

void Decoder::parse_chrm() {
    // Spec 6.11: at most one CHRM; model 1 = ratio chroma, which needs YUV and a positive log_epsilon.
    const std::vector<size_t> cs = of_type(kCHRM);
    if (cs.empty()) return;
    if (cs.size() > 1)
        rep.add(issue::kChroma, Severity::Error, "CHRM", int64_t(chunks[cs[1]].entry_offset),
                num(cs.size()) + " CHRM chunks, expected at most 1");
    const size_t i = cs[0];
    std::vector<uint8_t> b;
    if (!load(i, kChrmBytes, issue::kChroma, Severity::Error, "8 bytes (u32 model, u32 reserved)", b)) return;
    const uint32_t model = u32(&b[0]);
    if (model != kChrmRatio) {
        rep.add(issue::kChroma, Severity::Error, label(i), at(i, 0),
                "colour model " + num(model) + ", expected 1 (ratio chroma)" + where(i, 0));
        return;
    }
    if (u32(&b[4]) != 0)
        rep.add(issue::kChroma, Severity::Error, label(i), at(i, 4), "reserved field is not 0" + where(i, 4));
    if (!mat.pre.yuv)
        rep.add(issue::kChroma, Severity::Error, label(i), at(i, 0),
                "ratio chroma (CHRM) needs the YUV transform, and META's pre-processing bit 1 is clear" + where(i, 0));
    if (!(std::isfinite(mat.pre.log_epsilon) && mat.pre.log_epsilon > 0))
        rep.add(issue::kChroma, Severity::Error, label(i), at(i, 0),
                "ratio chroma (CHRM) needs META's log_epsilon finite and > 0" + where(i, 0));
    mat.pre.ratio_chroma = true;
}

void Decoder::parse_norm() {
    // Spec 6.2, 6.12: one table, NORM (f32) or NRMH (f16 byte planes, v1.4), exactly when normalised.
    const std::vector<size_t> norms = of_type(kNORM), halves = of_type(kNRMH);
    std::vector<size_t> tables = norms;
    tables.insert(tables.end(), halves.begin(), halves.end());
    std::sort(tables.begin(), tables.end());  // index order: "the first" of several (spec 5.1)
    if (!mat.pre.normalize) {
        if (!tables.empty())
            rep.add(issue::kNormPresence, Severity::Error, fourcc_name(chunks[tables[0]].type), int64_t(chunks[tables[0]].entry_offset),
                    fourcc_name(chunks[tables[0]].type) + " chunk although META says the data are not normalised");
        return;
    }
    if (tables.size() != 1) {
        if (tables.empty()) {
            rep.add(issue::kNormPresence, Severity::Error, "NORM", -1, "META says normalised, but there is no NORM or NRMH chunk");
            return;
        }
        const ChunkInfo& second = chunks[tables[1]];
        rep.add(issue::kNormPresence, Severity::Error, fourcc_name(second.type), int64_t(second.entry_offset),
                !norms.empty() && !halves.empty()
                    ? "both NORM and NRMH: a material has one normalisation table"
                    : num(tables.size()) + " " + fourcc_name(second.type) + " chunks, expected 1");
    }
    const size_t i = tables[0];
    const bool half = chunks[i].type == kNRMH;
    const uint64_t J = uint64_t(mat.lights.size()) * mat.views.size();
    std::vector<uint8_t> b;
    if (half ? !load(i, 4 * J, issue::kNormHalfSize, Severity::Error, "2 x nL x nV float16 in two byte planes", b)
             : !load(i, 8 * J, issue::kNormSize, Severity::Error, "2 x nL x nV float32", b))
        return;
    mat.pre.mean.resize(size_t(J));
    mat.pre.stddev.resize(size_t(J));
    bool reported = false;
    for (uint64_t j = 0; j < J; ++j) {
        if (half) {
            // Spec 6.12: pattern i (means 0..J-1, then stddevs) has its high byte at i, its low byte at 2J + i.
            const uint16_t hm = uint16_t(b[j] << 8 | b[2 * J + j]), hs = uint16_t(b[J + j] << 8 | b[3 * J + j]);
            mat.pre.mean[j] = half_to_float(hm);
            mat.pre.stddev[j] = half_to_float(hs);
            const bool mean_ok = detail::nrmh_mean_ok(hm), std_ok = detail::nrmh_stddev_ok(hs);
            if (!reported && (!mean_ok || !std_ok)) {
                const uint64_t pos = mean_ok ? J + j : j;  // the high byte: sign and exponent
                char pattern[8];
                std::snprintf(pattern, sizeof pattern, "0x%04X", unsigned(mean_ok ? hs : hm));
                rep.add(issue::kNormHalfValues, Severity::Error, label(i), at(i, pos),
                        (mean_ok ? "stddev[" + num(j) + "] = f16 " + pattern + ", must be finite and > 0"
                                 : "mean[" + num(j) + "] = f16 " + pattern + " is not finite") + where(i, pos));
                reported = true;
            }
            continue;
        }
        mat.pre.mean[j] = f32(&b[4 * j]);
        mat.pre.stddev[j] = f32(&b[4 * (J + j)]);
        const bool mean_ok = std::isfinite(mat.pre.mean[j]);
        if (!reported && (!mean_ok || !(std::isfinite(mat.pre.stddev[j]) && mat.pre.stddev[j] > 0))) {
            const uint64_t pos = mean_ok ? 4 * (J + j) : 4 * j;
            rep.add(issue::kNormValues, Severity::Error, label(i), at(i, pos),
                    (mean_ok ? "stddev[" + num(j) + "] = " + json::num(mat.pre.stddev[j]) + ", must be finite and > 0"
                             : "mean[" + num(j) + "] is not finite") + where(i, pos));
            reported = true;
        }
    }
}

void Decoder::parse_emet() {
    const std::vector<size_t> metas = of_type(kEMET);
    if (metas.size() != 1)
        rep.add(issue::kMetaCount, Severity::Fatal, "EMET", -1, metas.empty() ? "no EMET chunk" : num(metas.size()) + " EMET chunks, expected 1");
    const size_t mi = metas[0];
    const ChunkInfo& mc = chunks[mi];
    if (mc.uncompressed_bytes < kEmetFixedBytes || mc.uncompressed_bytes > kEmetFixedBytes + kMaxChannels * kEmetChannelBytes)
        rep.add(issue::kMetaSize, Severity::Fatal, "EMET", int64_t(mc.entry_offset + entry::uncompressed_bytes),
                "EMET is " + num(mc.uncompressed_bytes) + " bytes, expected 48, 64 or 80");
    if (!load(mi, mc.uncompressed_bytes, issue::kMetaSize, Severity::Fatal, "", emet_raw)) throw Stop{};
    const uint8_t* p = emet_raw.data();
    auto fail = [&](int id, Severity s, uint64_t pos, const std::string& msg) { rep.add(id, s, "EMET", at(mi, pos), msg + where(mi, pos)); };
    Shape s{u32(p + emet::m1), u32(p + emet::m2), u32(p + emet::nL), u32(p + emet::nV)};
    const uint32_t K = u32(p + emet::K), C = u32(p + emet::channel_count);
    const char* names[] = {"m1", "m2", "nL", "nV", "K"};
    for (uint32_t f = 0; f < 5; ++f)
        if (u32(p + 4 * f) == 0) fail(issue::kMetaDimensions, Severity::Fatal, 4 * f, std::string(names[f]) + " is 0");
    if (s.size() >= kMaxShapeSize) fail(issue::kMetaDimensions, Severity::Fatal, emet::m1, "m1*m2*nL*nV = " + num(s.size()) + ", must be < 2^24");
    if (K > kMaxK) fail(issue::kMetaDimensions, Severity::Fatal, emet::K, "K = " + num(K) + ", at most 256");
    if (C == 0 || C > kMaxChannels) fail(issue::kMetaChannels, Severity::Fatal, emet::channel_count, num(C) + " channels, expected 1 to 3");
    if (emet_raw.size() != kEmetFixedBytes + uint64_t(kEmetChannelBytes) * C)
        fail(issue::kMetaSize, Severity::Fatal, emet::channel_count,
             "EMET is " + num(emet_raw.size()) + " bytes, " + num(C) + " channels need " + num(kEmetFixedBytes + uint64_t(kEmetChannelBytes) * C));
    // Offsets 24 and 28 are reserved in every version (1.2's joint_rank is per channel, spec 6.9).
    if (!newer_minor && (u32(p + emet::reserved0) || u32(p + emet::reserved)))
        fail(issue::kMetaReserved, Severity::Error, u32(p + emet::reserved0) ? emet::reserved0 : emet::reserved, "reserved EMET fields are not 0");
    joint_ranks.assign(C, 0);
    ens.channels.resize(C);
    std::string earlier;
    for (uint32_t c = 0; c < C; ++c) {
        const ChannelRecord r = parse_channel_record(p, kEmetFixedBytes + uint64_t(kEmetChannelBytes) * c, c, RecordOf::Emet,
                                                     earlier, s, hdr.minor, newer_minor, fail);
        joint_ranks[c] = r.joint_rank;
        EnsembleChannel& ch = ens.channels[c];
        ch.name = r.name;
        ch.tau = r.tau;
        ch.epsilon = r.epsilon;
        ch.ensemble.K = K;
        ch.ensemble.shape = s;
        ch.ensemble.joint_rank = r.joint_rank;
        earlier += r.name;
    }
}

void Decoder::parse_trai() {
    const std::vector<size_t> t = of_type(ktrai);
    if (t.empty()) return;
    std::vector<uint8_t> b;
    if (!load(t[0], chunks[t[0]].uncompressed_bytes, issue::kDecompression, Severity::Error, "", b)) return;
    ens.training_json.assign(b.begin(), b.end());
    if (!valid_utf8(ens.training_json))
        rep.add(issue::kMetaText, Severity::Warning, label(t[0]), int64_t(chunks[t[0]].offset), "training metadata is not valid UTF-8");
}

}  // namespace btfz
