// The checking reader: dictionaries (DICT, spec 6.3), the reference to an external ensemble (ENSR,
// 6.4) and attaching it, the orthonormality warning, and the ensemble content hash (7.3).
#include "decoder_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "btfz/half.hpp"
#include "sha256.hpp"

namespace btfz {
using namespace decoding;

void Decoder::parse_dicts(size_t C, uint32_t K, const Shape& s, std::vector<Ensemble*> into) {
    std::vector<std::vector<size_t>> per(C);
    for (size_t i : of_type(kDICT)) {
        if (chunks[i].channel >= C)
            rep.add(issue::kChunkTarget, Severity::Error, label(i), int64_t(chunks[i].entry_offset + entry::channel),
                    "DICT for channel " + num(chunks[i].channel) + ", the file has " + num(C));
        else
            per[chunks[i].channel].push_back(i);
    }
    dict_raw.assign(C, {});
    const uint64_t elements = uint64_t(K) * (uint64_t(s.m1) * s.m1 + uint64_t(s.m2) * s.m2 + uint64_t(s.nL) * s.nL + uint64_t(s.nV) * s.nV);
    for (size_t c = 0; c < C; ++c) {
        const std::string name = hdr.kind == kKindMaterial ? std::string(1, mat.channels[c].name) : std::string(1, ens.channels[c].name);
        if (per[c].size() != 1) {
            rep.add(issue::kDictPresence, Severity::Error, "DICT[" + name + "]", per[c].empty() ? -1 : int64_t(chunks[per[c][1]].entry_offset),
                    per[c].empty() ? "no dictionary chunk for channel " + name : num(per[c].size()) + " dictionary chunks for channel " + name);
            if (per[c].empty()) continue;
        }
        const size_t i = per[c][0];
        std::vector<uint8_t>& b = dict_raw[c];
        if (!load(i, 2 * elements, issue::kDictSize, Severity::Error, "fp16 x K x (m1^2 + m2^2 + nL^2 + nV^2)", b)) continue;
        Ensemble& e = *into[c];
        e.K = K;
        e.shape = s;
        uint64_t pos = 0;
        bool reported = false;
        for (int j = 0; j < 4; ++j) {
            const uint64_t n = uint64_t(K) * s.dim(j) * s.dim(j);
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
    if (!of_type(kDICT).empty())
        rep.add(issue::kEnsrPresence, Severity::Error, "DICT", int64_t(chunks[of_type(kDICT)[0]].entry_offset),
                "DICT chunk in a material whose META says the ensemble is external");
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
    auto check = [&](const Ensemble& e, char name) {
        for (int j = 0; j < 4; ++j) {
            const uint32_t n = e.shape.dim(j);
            if (e.mode[j].size() != uint64_t(e.K) * n * n) return;
            for (uint32_t k = 0; k < e.K; ++k) {
                const float* U = &e.mode[j][size_t(k) * n * n];
                double worst = 0;
                for (uint32_t a = 0; a < n; ++a)
                    for (uint32_t b = a; b < n; ++b) {
                        double s = 0;
                        for (uint32_t r = 0; r < n; ++r) s += double(U[a * n + r]) * U[b * n + r];
                        worst = std::max(worst, std::fabs(s - (a == b ? 1.0 : 0.0)));
                    }
                if (worst > 1e-2) {
                    char buf[160];
                    std::snprintf(buf, sizeof buf, "dictionary %u mode %d of channel %c is not orthonormal (max |U^T U - I| = %.3g > 0.01)",
                                  k, j + 1, name, worst);
                    rep.add(issue::kDictOrthonormal, Severity::Warning, std::string("DICT[") + name + "]", -1, buf);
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
