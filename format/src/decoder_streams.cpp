// The checking reader: the coefficient streams (spec 6.5, 6.6, 6.8): which chunk holds which stream
// of which tile, one tile of one channel (plain or layered), and the whole material.
#include "decoder_internal.hpp"

#include <algorithm>

#include "layered.hpp"
#include "quantised.hpp"

namespace btfz {
using namespace decoding;

void Decoder::build_stream_table() {
    const uint64_t C = mat.channels.size(), T = tiling.count();
    // Bounded by the index size before the table is allocated: every slot needs a chunk.
    if (C * T * 4 > chunks.size()) {
        rep.add(issue::kStreamPresence, Severity::Error, "index", header::chunk_count,
                num(T) + " tiles x " + num(C) + " channels need " + num(C * T * 4) + " stream chunks, the index has " + num(chunks.size()) + " entries");
        streams_ok = false;
        return;
    }
    stream_slot.assign(size_t(C * T * 4), -1);
    bool old_minor_reported = false;
    for (size_t i = 0; i < chunks.size(); ++i) {
        const ChunkInfo& c = chunks[i];
        if (!stream_type(c.type) || !usable[i]) continue;
        // Spec 4 and 6.8: the layered encoding came with 1.1, so a 1.0 file cannot use it.
        if ((c.type == kLAYL || c.type == kLAYV) && hdr.minor < kVersionMinorLayered && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, label(i), int64_t(c.entry_offset),
                    fourcc_name(c.type) + " (layered stream encoding, v1.1) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        // Spec 4 and 6.10: quantised values came with 1.3.
        if (c.type == kLAYQ && hdr.minor < kVersionMinorQuantised && !old_minor_reported) {
            rep.add(issue::kMinorTooOld, Severity::Error, label(i), int64_t(c.entry_offset),
                    "LAYQ (quantised values, v1.3) in a file of minor version " + num(hdr.minor));
            old_minor_reported = true;
        }
        if (c.channel >= C || c.tile >= T) {
            rep.add(issue::kChunkTarget, Severity::Error, label(i), int64_t(c.entry_offset + (c.channel >= C ? entry::channel : entry::tile)),
                    "stream chunk for channel " + num(c.channel) + " tile " + num(c.tile) + ", the file has " + num(C) + " channels and " + num(T) + " tiles");
            usable[i] = false;
            continue;
        }
        int64_t& slot = stream_slot[size_t((c.channel * T + c.tile) * 4 + stream_of(c.type))];
        if (slot >= 0) {
            rep.add(issue::kStreamPresence, Severity::Error, label(i), int64_t(c.entry_offset), "repeated stream chunk " + label(i));
            continue;
        }
        slot = int64_t(i);
    }
    size_t missing = 0;
    for (uint64_t k = 0; k < stream_slot.size(); ++k) {
        if (stream_slot[k] >= 0) continue;
        if (++missing <= 8) {
            const uint64_t c = k / 4 / T, t = (k / 4) % T;
            rep.add(issue::kStreamPresence, Severity::Error,
                    fourcc_name(kStreamTypes[k % 4]) + "[" + mat.channels[c].name + "] tile " + num(t), -1,
                    "missing stream chunk " + fourcc_name(kStreamTypes[k % 4]) + " of channel " + mat.channels[c].name + ", tile " + num(t));
        }
    }
    if (missing > 8)
        rep.add(issue::kStreamPresence, Severity::Error, "index", -1, num(missing - 8) + " more stream chunks missing");
}

bool Decoder::tile(size_t c, uint32_t t, TileData& out) {
    out = TileData{};
    out.tile = t;
    if (!streams_ok || c >= mat.channels.size() || t >= tiling.count()) return false;
    const SparseChannel& ch = mat.channels[c];
    const int64_t* slot = &stream_slot[size_t((c * tiling.count() + t) * 4)];
    for (int s = 0; s < 4; ++s)
        if (slot[s] < 0) return false;  // reported by build_stream_table
    const uint64_t n = tiling.patch_count(t);
    std::vector<uint8_t> b;
    const size_t mi = size_t(slot[kStreamMemb]), ci = size_t(slot[kStreamCnts]), li = size_t(slot[kStreamLocs]), vi = size_t(slot[kStreamVals]);
    if (!load(mi, n, issue::kStreamPatchSize, Severity::Error, "1 byte x " + num(n) + " patches", b)) return false;
    out.patches = tiling.patches(t);  // n entries: no larger than the MEMB payload just read
    out.membership = b;
    for (uint64_t k = 0; k < n; ++k)
        if (out.membership[k] >= mat.K) {
            rep.add(issue::kMembership, Severity::Error, label(mi), at(mi, k),
                    "membership " + num(out.membership[k]) + " of patch " + num(out.patches[k]) + " is not < K = " + num(mat.K) + where(mi, k));
            break;
        }
    if (!load(ci, 2 * n, issue::kStreamPatchSize, Severity::Error, "2 bytes x " + num(n) + " patches", b)) return false;
    out.counts.resize(size_t(n));
    uint64_t total = 0;
    bool reported = false;
    for (uint64_t k = 0; k < n; ++k) {
        out.counts[k] = u16(&b[2 * k]);
        total += out.counts[k];
        if (out.counts[k] > ch.tau && !reported) {
            rep.add(issue::kCount, Severity::Error, label(ci), at(ci, 2 * k),
                    "count " + num(out.counts[k]) + " of patch " + num(out.patches[k]) + " exceeds tau = " + num(ch.tau) + where(ci, 2 * k));
            reported = true;
        }
    }
    // Spec 6.8, 6.10: LAYL goes with LAYV or LAYQ and LOCS with VALS, since the layered order pairs them.
    const bool lay = chunks[li].type == kLAYL;
    const bool quant = chunks[vi].type == kLAYQ;
    if (lay != (chunks[vi].type == kLAYV || quant)) {
        rep.add(issue::kLayeredMixed, Severity::Error, label(vi), int64_t(chunks[vi].entry_offset),
                label(li) + " and " + label(vi) + " use different stream encodings (LAYL pairs with LAYV" +
                    (quant ? " or LAYQ" : "") + ", LOCS with VALS)");
        return false;
    }
    if (!load(li, 3 * total, issue::kCoefficientSize, Severity::Error, "3 bytes x " + num(total) + " coefficients", b)) return false;
    std::vector<uint8_t> vb;
    // LAYQ (spec 6.10): 4 header bytes, an f16 scale per patch with a count > 0, a u8 code per coefficient.
    uint64_t scaled = 0;
    for (uint64_t k = 0; k < n; ++k) scaled += out.counts[k] > 0;
    const uint64_t codes_at = kLayqHeaderBytes + 2 * scaled;
    if (quant) {
        if (!load(vi, codes_at + total, issue::kCoefficientSize, Severity::Error,
                  "4 + 2 bytes x " + num(scaled) + " patches with coefficients + 1 byte x " + num(total) + " coefficients", vb))
            return false;
    } else if (!load(vi, 2 * total, issue::kCoefficientSize, Severity::Error, "2 bytes x " + num(total) + " coefficients", vb)) {
        return false;
    }
    out.locations.resize(size_t(total));
    out.values.resize(size_t(total));
    // Byte offset (low byte) of the q-th coefficient in its payloads, for messages.
    std::vector<uint32_t> stored;
    // Spec 6.6, 6.9: locations index the core, m1 m2 nL nV (separable) or m1 m2 r (joint).
    const uint64_t size = ch.ensemble.core_size();
    const std::string bound = ch.ensemble.joint() ? " is not < m1*m2*r = " : " is not < m1*m2*nL*nV = ";
    bool bad_range = false, bad_dup = false, bad_order = false, bad_value = false;
    auto lpos = [&](uint64_t q) { return lay ? uint64_t(stored[q]) : 3 * q; };
    auto vpos = [&](uint64_t q) { return quant ? codes_at + stored[q] : lay ? uint64_t(stored[q]) : 2 * q; };
    // The values in element order: LAYV planes, or LAYQ codes decoded against their patch's scale.
    std::vector<uint16_t> elem;
    if (lay && !quant) {
        elem.resize(size_t(total));
        for (uint64_t q = 0; q < total; ++q) elem[q] = uint16_t(vb[q] | vb[total + q] << 8);
    } else if (quant) {
        elem.assign(size_t(total), 0);
        const unsigned d = vb[0];
        if (d < kLayqMinDrop || d > kLayqMaxDrop) {
            rep.add(issue::kQuantHeader, Severity::Error, label(vi), at(vi, 0),
                    "drop_bits " + num(d) + " is not 1..10" + where(vi, 0));
            return false;
        }
        for (uint64_t j = 1; j < kLayqHeaderBytes; ++j)
            if (vb[j] && !newer_minor) {
                rep.add(issue::kQuantHeader, Severity::Error, label(vi), at(vi, j),
                        "reserved byte " + num(j) + " is " + num(vb[j]) + ", not 0" + where(vi, j));
                break;
            }
        bool bad_scale = false, bad_code = false, bad_min = false;
        uint64_t start = 0, sj = 0;
        for (uint64_t k = 0; k < n; ++k) {
            const uint64_t cnt = out.counts[k];
            if (!cnt) continue;
            const uint64_t spos = kLayqHeaderBytes + 2 * sj++;
            const uint16_t scale = u16(&vb[spos]);
            if ((scale == 0 || scale >= 0x7c00) && !bad_scale) {
                rep.add(issue::kQuantHeader, Severity::Error, label(vi), at(vi, spos),
                        "scale 0x" + hash_hex_u32(scale).substr(6) + " of patch " + num(out.patches[k]) +
                            (scale == 0 ? " is 0" : scale & 0x8000 ? " is negative" : " is Inf or NaN") + where(vi, spos));
                bad_scale = true;
            }
            unsigned kmin = 0xFF;
            for (uint64_t q = start; q < start + cnt; ++q) {
                const uint8_t c = vb[codes_at + q];
                kmin = std::min(kmin, unsigned(c & 0x7F));
                const int32_t v = quantised::decode(scale, d, c);
                if (v < 0 && !bad_code && scale && scale < 0x7c00) {
                    rep.add(issue::kQuantCode, Severity::Error, label(vi), at(vi, codes_at + q),
                            "code " + num(c) + " (k = " + num(c & 0x7F) + ") of patch " + num(out.patches[k]) + ": k << " + num(d) +
                                " is not < the scale " + num(scale) + " (the magnitude would be <= 0)" + where(vi, codes_at + q));
                    bad_code = true;
                }
                elem[q] = v < 0 ? 0 : uint16_t(v);
            }
            if (kmin != 0 && !bad_min && !bad_scale) {
                rep.add(issue::kQuantScale, Severity::Error, label(vi), at(vi, codes_at + start),
                        "no code of patch " + num(out.patches[k]) + " has k = 0 (its smallest k is " + num(kmin) +
                            "): the scale must be the patch's largest magnitude" + where(vi, codes_at + start));
                bad_min = true;
            }
            start += cnt;
        }
        if (bad_scale || bad_code) return false;
    }
    if (!lay) {
        for (uint64_t k = 0; k < total; ++k) out.locations[k] = bytes::u24(&b[3 * k]);
        for (uint64_t k = 0; k < total; ++k) out.values[k] = u16(&vb[2 * k]);
    } else {
        // Planes: byte j of element i at j N + i. Per patch and layer, deltas accumulate from 0;
        // after the first of a layer a delta of 0 would repeat a location (8011). A sum past the
        // data-point size (8006) is reported at the first delta that reaches it.
        std::vector<uint32_t> loc(static_cast<size_t>(total));
        const std::vector<uint16_t>& val = elem;
        stored.resize(size_t(total));
        bool bad_layer = false;
        uint64_t start = 0;
        for (uint64_t k = 0; k < n; ++k) {
            const uint64_t cnt = out.counts[k];
            for (uint64_t s = 0; s < cnt; s = layered::next_boundary(s)) {
                const uint64_t e = std::min<uint64_t>(layered::next_boundary(s), cnt);
                uint64_t prev = 0;
                for (uint64_t q = start + s; q < start + e; ++q) {
                    const uint64_t d = uint64_t(b[q]) | uint64_t(b[total + q]) << 8 | uint64_t(b[2 * total + q]) << 16;
                    if (q > start + s && d == 0 && !bad_layer) {
                        rep.add(issue::kLayeredOrder, Severity::Error, label(li), at(li, q),
                                "location delta 0 in layer [" + num(s) + ", " + num(e) + ") of patch " + num(out.patches[k]) +
                                    ": locations must increase within a layer" + where(li, q));
                        bad_layer = true;
                    }
                    prev += d;  // < 2^40: at most 65535 deltas below 2^24
                    if (prev >= size && !bad_range) {
                        rep.add(issue::kLocationRange, Severity::Error, label(li), at(li, q),
                                "location " + num(prev) + " (sum of the deltas of layer [" + num(s) + ", " + num(e) + ") of patch " +
                                    num(out.patches[k]) + ")" + bound + num(size) + where(li, q));
                        bad_range = true;
                    }
                    loc[q] = uint32_t(std::min<uint64_t>(prev, 0xFFFFFFFFu));
                    stored[q] = uint32_t(q);
                }
                // Back to the canonical magnitude order within the layer (spec 6.8).
                std::sort(stored.begin() + long(start + s), stored.begin() + long(start + e), [&](uint32_t x, uint32_t y) {
                    return layered::canonical_before(val[x], loc[x], val[y], loc[y]);
                });
            }
            start += cnt;
        }
        for (uint64_t q = 0; q < total; ++q) {
            out.locations[q] = loc[stored[q]];
            out.values[q] = val[stored[q]];
        }
    }
    std::vector<uint32_t> sorted;
    uint64_t first = 0;
    for (uint64_t k = 0; k < n; ++k) {
        const uint64_t end = first + out.counts[k];
        for (uint64_t q = first; q < end; ++q) {
            if (out.locations[q] >= size && !bad_range) {
                rep.add(issue::kLocationRange, Severity::Error, label(li), at(li, lpos(q)),
                        "location " + num(out.locations[q]) + " of patch " + num(out.patches[k]) + bound + num(size) + where(li, lpos(q)));
                bad_range = true;
            }
            const uint16_t v = out.values[q];
            if ((v & 0x7c00) == 0x7c00 && !bad_value) {
                rep.add(issue::kValueFinite, Severity::Error, label(vi), at(vi, vpos(q)), "coefficient value is Inf or NaN" + where(vi, vpos(q)));
                bad_value = true;
            }
            if (q > first && (v & 0x7fff) > (out.values[q - 1] & 0x7fff) && !bad_order) {
                rep.add(issue::kValueOrder, Severity::Error, label(vi), at(vi, vpos(q)),
                        "coefficients of patch " + num(out.patches[k]) + " are not ordered by decreasing |value|" + where(vi, vpos(q)));
                bad_order = true;
            }
        }
        if (!bad_dup) {
            sorted.assign(out.locations.begin() + first, out.locations.begin() + end);
            std::sort(sorted.begin(), sorted.end());
            const auto d = std::adjacent_find(sorted.begin(), sorted.end());
            if (d != sorted.end()) {
                uint64_t q = first;
                while (out.locations[q] != *d) ++q;
                rep.add(issue::kLocationDuplicate, Severity::Error, label(li), at(li, lpos(q)),
                        "location " + num(*d) + " appears twice in patch " + num(out.patches[k]) + where(li, lpos(q)));
                bad_dup = true;
            }
        }
        first = end;
    }
    return true;
}

void Decoder::check_all_tiles() {
    if (!streams_ok || stream_slot.empty()) return;
    TileData t;
    for (size_t c = 0; c < mat.channels.size(); ++c)
        for (uint32_t k = 0; k < tiling.count(); ++k) tile(c, k, t);
}

Material Decoder::read_all() {
    if (hdr.kind != kKindMaterial) throw std::logic_error("btfz: read_all on an ensemble file");
    if (external && !attached)
        rep.add(issue::kEnsembleNotFound, Severity::Error, "ENSR", int64_t(chunks.empty() ? 0 : chunks[ensr_chunk].offset),
                "external ensemble " + hash_hex(ens_hash) + " (" + ens_name + ") was not found");
    Material m = mat;
    load_extras(m.extra_chunks);
    const uint32_t P = m.patch_count();
    const uint32_t T = uint32_t(tiling.count());
    for (size_t c = 0; c < m.channels.size(); ++c) {
        SparseChannel& ch = m.channels[c];
        std::vector<TileData> tiles(T);
        for (uint32_t t = 0; t < T; ++t)
            if (!tile(c, t, tiles[t])) throw FormatError(ErrorKind::Corrupt, issue::kStreamPresence, "tile " + num(t), 0, "tile could not be read");
        // Allocated only now that every tile's MEMB chunk (P bytes in all) has been read.
        ch.membership.assign(P, 0);
        ch.counts.assign(P, 0);
        uint64_t total = 0;
        for (uint32_t t = 0; t < T; ++t) {
            for (size_t k = 0; k < tiles[t].patches.size(); ++k) {
                ch.membership[tiles[t].patches[k]] = tiles[t].membership[k];
                ch.counts[tiles[t].patches[k]] = tiles[t].counts[k];
            }
            total += tiles[t].locations.size();
        }
        std::vector<uint64_t> first(P + 1, 0);
        for (uint32_t p = 0; p < P; ++p) first[p + 1] = first[p] + ch.counts[p];
        ch.locations.resize(size_t(total));
        ch.values.resize(size_t(total));
        for (uint32_t t = 0; t < T; ++t) {
            const TileData& d = tiles[t];
            uint64_t q = 0;
            for (size_t k = 0; k < d.patches.size(); ++k) {
                const uint64_t dst = first[d.patches[k]];
                for (uint32_t i = 0; i < d.counts[k]; ++i, ++q) {
                    ch.locations[size_t(dst + i)] = d.locations[size_t(q)];
                    ch.values[size_t(dst + i)] = d.values[size_t(q)];
                }
            }
            tiles[t] = TileData{};
        }
    }
    return m;
}

}  // namespace btfz
