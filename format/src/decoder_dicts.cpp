// The checking reader: dictionaries (DICT, spec 6.3; DICJ, joint angular, 6.9), the reference to an
// external ensemble (ENSR, 6.4) and attaching it, the orthonormality warning, and the ensemble
// content hash (7.3).
#include "decoder_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "btfz/half.hpp"
#include "sha256.hpp"
#include "orthonormal_check.hpp"

namespace btfz {
using namespace decoding;

void Decoder::parse_dicts(size_t C, uint32_t K, const Shape& s, std::vector<Ensemble*> into) {
    // Spec 6.9: each channel has one DICJ when its joint_rank (META / EMET channel record) is > 0 and
    // one DICT when it is 0; the other type for that channel is 7001.
    auto rank_of = [&](size_t c) { return c < joint_ranks.size() ? joint_ranks[c] : 0u; };
    auto name_of = [&](size_t c) {
        return hdr.kind == kKindMaterial ? std::string(1, mat.channels[c].name) : std::string(1, ens.channels[c].name);
    };
    std::vector<std::vector<size_t>> per(C);
    for (uint32_t type : {kDICT, kDICJ}) {
        bool wrong_reported = false;
        for (size_t i : of_type(type)) {
            const size_t c = chunks[i].channel;
            if (c >= C) {
                rep.add(issue::kChunkTarget, Severity::Error, label(i), int64_t(chunks[i].entry_offset + entry::channel),
                        fourcc_name(type) + " for channel " + num(c) + ", the file has " + num(C));
            } else if ((rank_of(c) ? kDICJ : kDICT) != type) {
                if (!wrong_reported)
                    rep.add(issue::kDictPresence, Severity::Error, label(i), int64_t(chunks[i].entry_offset),
                            fourcc_name(type) + " chunk for channel " + name_of(c) + ", whose dictionaries are " +
                                (rank_of(c) ? "joint (" + std::string(hdr.kind == kKindMaterial ? "META" : "EMET") + " channel joint_rank " +
                                                  num(rank_of(c)) + "), which are DICJ"
                                            : std::string("separable (joint_rank 0, or minor version < 2), which are DICT")));
                wrong_reported = true;
            } else {
                per[c].push_back(i);
            }
        }
    }
    dict_raw.assign(C, {});
    for (size_t c = 0; c < C; ++c) {
        const uint32_t r = rank_of(c);
        const std::string type = fourcc_name(r ? kDICJ : kDICT);
        Ensemble kind;  // the sizes of the channel's kind (model.hpp): K (m1^2 + m2^2 + nL^2 + nV^2) or K (m1^2 + m2^2 + nL nV r)
        kind.K = K;
        kind.shape = s;
        kind.joint_rank = r;
        const uint64_t elements = kind.element_count();
        const std::string name = name_of(c);
        if (per[c].size() != 1) {
            rep.add(issue::kDictPresence, Severity::Error, type + "[" + name + "]", per[c].empty() ? -1 : int64_t(chunks[per[c][1]].entry_offset),
                    per[c].empty() ? "no " + type + " chunk for channel " + name : num(per[c].size()) + " dictionary chunks for channel " + name);
            if (per[c].empty()) continue;
        }
        const size_t i = per[c][0];
        std::vector<uint8_t>& b = dict_raw[c];
        if (!load(i, 2 * elements, issue::kDictSize, Severity::Error,
                  r ? "fp16 x K x (m1^2 + m2^2 + nL*nV*r)" : "fp16 x K x (m1^2 + m2^2 + nL^2 + nV^2)", b))
            continue;
        Ensemble& e = *into[c];
        e.K = K;
        e.shape = s;
        e.joint_rank = r;
        uint64_t pos = 0;
        bool reported = false;
        for (int j = 0; j < 4; ++j) {
            const uint64_t n = uint64_t(K) * e.rows(j) * e.atoms(j);
            e.mode[j].resize(size_t(n));
            for (uint64_t k = 0; k < n; ++k, pos += 2) {
                const uint16_t h = u16(&b[pos]);
                if ((h & 0x7c00) == 0x7c00 && !reported) {
                    rep.add(issue::kDictValues, Severity::Error, label(i), at(i, pos), "dictionary element is Inf or NaN" + where(i, pos));
                    reported = true;
                }
                e.mode[j][k] = half_to_float(h);
            }
        }
    }
}

void Decoder::parse_ensr() {
    for (uint32_t t : {kDICT, kDICJ})
        if (!of_type(t).empty()) {
            rep.add(issue::kEnsrPresence, Severity::Error, fourcc_name(t), int64_t(chunks[of_type(t)[0]].entry_offset),
                    fourcc_name(t) + " chunk in a material whose META says the ensemble is external");
            break;
        }
    const std::vector<size_t> refs = of_type(kENSR);
    if (refs.size() != 1) {
        rep.add(issue::kEnsrPresence, Severity::Error, "ENSR", refs.empty() ? -1 : int64_t(chunks[refs[1]].entry_offset),
                refs.empty() ? "META says the ensemble is external, but there is no ENSR chunk" : num(refs.size()) + " ENSR chunks, expected 1");
        if (refs.empty()) return;
    }
    const size_t i = refs[0];
    ensr_chunk = i;
    const uint64_t n = chunks[i].uncompressed_bytes;
    if (n < kHashBytes + 4 || n > kHashBytes + 4 + kEnsrMaxNameBytes) {
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", int64_t(chunks[i].entry_offset + entry::uncompressed_bytes),
                "ENSR is " + num(n) + " bytes, expected 36 to 291");
        return;
    }
    std::vector<uint8_t> b;
    if (!load(i, n, issue::kEnsrMalformed, Severity::Error, "", b)) return;
    std::memcpy(ens_hash.data(), b.data(), kHashBytes);
    const uint32_t len = u32(&b[kHashBytes]);
    if (uint64_t(len) + kHashBytes + 4 != n) {
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", at(i, kHashBytes), "file name length " + num(len) + " does not match the chunk size" + where(i, kHashBytes));
        return;
    }
    ens_name.assign(reinterpret_cast<const char*>(&b[kHashBytes + 4]), len);
    if (ens_name.empty() || ens_name.find_first_of(std::string("/\\\0", 3)) != std::string::npos || ens_name == "." || ens_name == ".." ||
        !valid_utf8(ens_name))
        rep.add(issue::kEnsrMalformed, Severity::Error, "ENSR", at(i, kHashBytes + 4),
                "file name must be a non-empty UTF-8 name without path separators" + where(i, kHashBytes + 4));
}

void Decoder::check_orthonormality() {
    // Columns orthonormal: max |U^T U - I| over the atoms (spec 6.3; for the joint mode, J^T J - I_r, 6.9),
    // all entries or, for a large mode, the sample of orthonormal_check.hpp (spec section 10).
    auto check = [&](const Ensemble& e, char name) {
        for (int j = 0; j < e.mode_count(); ++j) {
            const uint64_t n = e.rows(j), atoms = e.atoms(j);
            if (e.mode[j].size() != uint64_t(e.K) * n * atoms) return;
            for (uint32_t k = 0; k < e.K; ++k) {
                const float* U = &e.mode[j][size_t(k * n * atoms)];
                const double worst = detail::orthonormality_error(U, n, atoms);
                if (worst > 1e-2) {
                    char buf[200];
                    if (e.joint() && j == 2)
                        std::snprintf(buf, sizeof buf,
                                      "dictionary %u joint mode of channel %c does not have orthonormal columns (max |J^T J - I| = %.3g > 0.01)",
                                      k, name, worst);
                    else
                        std::snprintf(buf, sizeof buf, "dictionary %u mode %d of channel %c is not orthonormal (max |U^T U - I| = %.3g > 0.01)",
                                      k, j + 1, name, worst);
                    rep.add(issue::kDictOrthonormal, Severity::Warning, std::string(e.joint() ? "DICJ[" : "DICT[") + name + "]", -1, buf);
                    return;
                }
            }
        }
    };
    if (hdr.kind == kKindMaterial) {
        if (!external)
            for (const auto& ch : mat.channels) check(ch.ensemble, ch.name);
    } else {
        for (const auto& ch : ens.channels) check(ch.ensemble, ch.name);
    }
}

void Decoder::attach(const EnsembleSet& e, const Hash256& hash) {
    if (!external) throw std::logic_error("btfz: attach_ensemble on a material with an embedded ensemble");
    const int64_t off = int64_t(chunks[ensr_chunk].offset);
    if (hash != ens_hash)
        rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off, "ensemble hash " + hash_hex(hash) + " is not the referenced " + hash_hex(ens_hash));
    for (auto& ch : mat.channels) {
        const EnsembleChannel* f = nullptr;
        for (const auto& ec : e.channels)
            if (ec.name == ch.name) f = &ec;
        if (!f) {
            rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off, std::string("referenced ensemble has no channel ") + ch.name);
            continue;
        }
        if (f->ensemble.K != mat.K || f->ensemble.shape != mat.shape()) {
            rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off,
                    std::string("referenced ensemble channel ") + ch.name + " has another K or m1 x m2 x nL x nV than META");
            continue;
        }
        // Spec 6.4, 6.9: the same dictionary kind channel by channel (joint_rank of the EMET and META records).
        if (f->ensemble.joint_rank != ch.ensemble.joint_rank) {
            rep.add(issue::kEnsembleMismatch, Severity::Error, "ENSR", off,
                    std::string("referenced ensemble channel ") + ch.name + " has joint rank " + num(f->ensemble.joint_rank) +
                        ", META's channel record says " + num(ch.ensemble.joint_rank));
            continue;
        }
        ch.ensemble = f->ensemble;
    }
    attached = true;
}

Hash256 Decoder::ensemble_hash() const {
    Sha256 h;
    h.update(emet_raw.data(), emet_raw.size());
    for (const auto& d : dict_raw) h.update(d.data(), d.size());
    return h.finish();
}

}  // namespace btfz
