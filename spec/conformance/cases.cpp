// Parsing cases.txt and building each case: a deterministic base file, edited by the case's
// operations (see README.md for the language).
#include "cases.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "btfz/container.hpp"
#include "btfz/half.hpp"
#include "btfz/layout.hpp"
#include "../../format/src/bytes.hpp"
#include "../../format/src/crc32c.hpp"

namespace btfz::conformance {
namespace {

std::vector<std::string> words(const std::string& s) {
    std::istringstream in(s);
    std::vector<std::string> w;
    for (std::string x; in >> x;) w.push_back(x);
    return w;
}
std::string trim(const std::string& s) {
    const size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
    return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

[[noreturn]] void fail(const Case& c, const std::string& msg) {
    throw std::runtime_error("cases.txt line " + std::to_string(c.line) + " (" + c.name + "): " + msg);
}

// Portable PRNG (splitmix64): the suite must come out the same with every standard library.
struct Rng {
    uint64_t s;
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0) * 2.0 - 1.0; }  // [-1, 1)
    uint32_t below(uint32_t n) { return uint32_t(next() % n); }
};

// n x cols (cols <= n) with orthonormal columns, column-major: Gram-Schmidt of a random matrix.
std::vector<float> orthonormal_columns(uint32_t n, uint32_t cols, Rng& rng) {
    std::vector<double> a(size_t(n) * cols);
    for (auto& x : a) x = rng.uniform();
    for (uint32_t c = 0; c < cols; ++c) {
        double* col = &a[size_t(c) * n];
        for (uint32_t d = 0; d < c; ++d) {
            const double* q = &a[size_t(d) * n];
            double dot = 0;
            for (uint32_t r = 0; r < n; ++r) dot += col[r] * q[r];
            for (uint32_t r = 0; r < n; ++r) col[r] -= dot * q[r];
        }
        double norm = 0;
        for (uint32_t r = 0; r < n; ++r) norm += col[r] * col[r];
        for (uint32_t r = 0; r < n; ++r) col[r] /= std::sqrt(norm);
    }
    std::vector<float> f(a.size());
    for (size_t i = 0; i < a.size(); ++i) f[i] = half_to_float(float_to_half(float(a[i])));
    return f;
}
std::vector<float> orthonormal(uint32_t n, Rng& rng) { return orthonormal_columns(n, n, rng); }

uint32_t num_param(const Base& b, const std::string& key, uint32_t def) {
    auto it = b.params.find(key);
    return it == b.params.end() ? def : uint32_t(std::stoul(it->second, nullptr, 0));
}
std::string str_param(const Base& b, const std::string& key, const std::string& def) {
    auto it = b.params.find(key);
    return it == b.params.end() ? def : it->second;
}
void pair_param(const Base& b, const std::string& key, uint32_t& x, uint32_t& y, uint32_t def) {
    const std::string v = str_param(b, key, std::to_string(def) + "x" + std::to_string(def));
    x = uint32_t(std::stoul(v.substr(0, v.find('x'))));
    y = uint32_t(std::stoul(v.substr(v.find('x') + 1)));
}

// joint=R or joint=R,R,R (spec 6.9): the joint rank of channel c, one value for every channel or one
// per channel (0 separable).
uint32_t joint_param(const Base& b, size_t c) {
    const std::string v = str_param(b, "joint", "0");
    std::vector<std::string> items;
    for (size_t s = 0, e; s <= v.size(); s = e + 1) {
        e = v.find(',', s);
        if (e == std::string::npos) e = v.size();
        items.push_back(v.substr(s, e - s));
    }
    return uint32_t(std::stoul(items.size() == 1 ? items[0] : items.at(c), nullptr, 0));
}
bool any_joint_param(const Base& b) {
    for (size_t c = 0; c < 3; ++c)
        if (joint_param(b, c)) return true;
    return false;
}

Material make_material(const Base& b) {
    Rng rng{num_param(b, "seed", 1)};
    // Dictionaries from their own stream, so bases with the same seed and shape share an ensemble.
    Rng dict_rng{0xD1C7ull + num_param(b, "seed", 1)};
    Material m;
    m.width = num_param(b, "width", 6);
    m.height = num_param(b, "height", 5);
    pair_param(b, "patch", m.m1, m.m2, 3);
    const uint32_t nL = num_param(b, "lights", 2), nV = num_param(b, "views", 2);
    for (uint32_t i = 0; i < nL; ++i) m.lights.push_back({0.3f * float(i), 1.f * float(i)});
    for (uint32_t i = 0; i < nV; ++i) m.views.push_back({0.25f * float(i), -0.5f * float(i)});
    m.K = num_param(b, "K", 2);
    m.pre.normalize = str_param(b, "normalize", "yes") == "yes";
    m.pre.yuv = str_param(b, "yuv", "yes") == "yes";
    m.pre.ratio_chroma = str_param(b, "chroma", "yuv") == "ratio";  // spec 6.11: CHRM, a 1.3 file
    // norm=f16 (spec 6.12): numbers that f16 does not hold exactly, so the writer's rounding matters.
    const bool norm_f16 = str_param(b, "norm", "f32") == "f16";
    if (m.pre.normalize)
        for (uint32_t j = 0; j < nL * nV; ++j) {
            m.pre.mean.push_back(norm_f16 ? float(-1.0 + 0.3 * j + 1.0 / 3) : float(-1.0 + 0.125 * j));
            m.pre.stddev.push_back(norm_f16 ? float(0.5 + 0.07 * j) : float(0.5 + 0.0625 * j));
        }
    m.writer = "btfz conformance";
    m.settings = "{\"base\": \"" + b.name + "\"}";
    const std::string channels = str_param(b, "channels", "YUV");
    const uint32_t tau = num_param(b, "tau", 3);
    const bool full = str_param(b, "full", "no") == "yes";
    // joint=R: joint angular dictionaries of rank R (spec 6.9): modes m1, m2 and (nL nV) x R; one
    // value for every channel or one per channel (e.g. 4,0,0: Y joint, U and V separable).
    const Shape s = m.shape();
    for (char name : channels) {
        const uint32_t joint = joint_param(b, m.channels.size());
        SparseChannel ch;
        ch.name = name;
        ch.tau = tau;
        ch.epsilon = 1e-5f;
        ch.ensemble.K = m.K;
        ch.ensemble.shape = s;
        ch.ensemble.joint_rank = joint;
        for (int j = 0; j < ch.ensemble.mode_count(); ++j)
            for (uint32_t k = 0; k < m.K; ++k) {
                const auto U = orthonormal_columns(ch.ensemble.rows(j), ch.ensemble.atoms(j), dict_rng);
                ch.ensemble.mode[j].insert(ch.ensemble.mode[j].end(), U.begin(), U.end());
            }
        for (uint32_t p = 0; p < m.patch_count(); ++p) {
            ch.membership.push_back(uint8_t(rng.below(m.K)));
            const uint32_t n = full ? tau : rng.below(tau + 1);
            ch.counts.push_back(uint16_t(n));
            // Distinct locations, values by decreasing magnitude (spec 6.6).
            std::vector<uint32_t> locs;
            while (locs.size() < n) {
                const uint32_t l = rng.below(uint32_t(ch.ensemble.core_size()));
                bool seen = false;
                for (uint32_t x : locs) seen |= x == l;
                if (!seen) locs.push_back(l);
            }
            std::vector<float> mags;
            for (uint32_t i = 0; i < n; ++i) mags.push_back(float(std::fabs(rng.uniform())) * 4.f + 0.01f);
            std::sort(mags.begin(), mags.end(), [](float a, float c) { return a > c; });
            for (uint32_t i = 0; i < n; ++i) {
                ch.locations.push_back(locs[i]);
                ch.values.push_back(float_to_half(rng.below(2) ? mags[i] : -mags[i]));
            }
        }
        m.channels.push_back(std::move(ch));
    }
    return m;
}

EnsembleSet make_ensemble(const Base& b) {
    const Material m = make_material(b);
    EnsembleSet e;
    for (const auto& ch : m.channels) e.channels.push_back(EnsembleChannel{ch.name, ch.tau, ch.epsilon, ch.ensemble});
    e.training_json = "{\"base\": \"" + b.name + "\", \"patches\": 0}";
    // training=long: metadata of the size `btfz train` writes (about 3 KB, nested objects, escapes,
    // non-ASCII), longer than any fixed buffer a report might use.
    if (str_param(b, "training", "short") == "long") {
        std::string t = "{\"base\": \"" + b.name + "\", \"patches\": 0, \"note\": \"line\\nbreak, \\\"quoted\\\", caf\\u00e9 \xC3\xA9\",\n"
                        " \"params\": {\"tau\": 3, \"epsilon\": 1e-05, \"dicts\": 2, \"seed\": null, \"log\": true},\n \"per_round\": [";
        for (int i = 0; i < 40; ++i)
            t += std::string(i ? ",\n  " : "\n  ") + "{\"round\": " + std::to_string(i + 1) + ", \"iterations\": " + std::to_string(10 + i % 7) +
                 ", \"error\": 0." + std::to_string(900 - 20 * i) + ", \"members\": [" + std::to_string(i) + ", " + std::to_string(40 - i) + "]}";
        e.training_json = t + "\n ]\n}\n";
    }
    return e;
}

uint64_t parse_u64(const Case& c, const std::string& s) {
    try {
        size_t used = 0;
        const uint64_t v = std::stoull(s, &used, 0);
        if (used != s.size()) fail(c, "not a number: " + s);
        return v;
    } catch (const std::logic_error&) {
        fail(c, "not a number: " + s);
    }
}
int64_t parse_i64(const Case& c, const std::string& s) {
    if (!s.empty() && s[0] == '-') return -int64_t(parse_u64(c, s.substr(1)));
    if (!s.empty() && s[0] == '+') return int64_t(parse_u64(c, s.substr(1)));
    return int64_t(parse_u64(c, s));
}

// Writes a typed value at p (bounds checked by the caller).
size_t type_size(const Case& c, const std::string& t) {
    if (t == "u8") return 1;
    if (t == "u16") return 2;
    if (t == "u24") return 3;
    if (t == "u32" || t == "f32") return 4;
    if (t == "u64") return 8;
    fail(c, "unknown type " + t);
}
void put(const Case& c, std::vector<uint8_t>& b, uint64_t off, const std::string& t, const std::string& v) {
    const size_t n = type_size(c, t);
    if (off > b.size() || n > b.size() - off) fail(c, "write at " + std::to_string(off) + " outside " + std::to_string(b.size()) + " bytes");
    uint8_t* p = &b[size_t(off)];
    if (t == "f32") {
        float f = v == "nan" ? NAN : v == "inf" ? INFINITY : std::stof(v);
        uint32_t x;
        std::memcpy(&x, &f, 4);
        bytes::set_u32(p, x);
        return;
    }
    const uint64_t x = parse_u64(c, v);
    for (size_t i = 0; i < n; ++i) p[i] = uint8_t(x >> (8 * i));
}

struct Selector {
    uint32_t type = 0;
    int channel = -1;
    int64_t tile = -1;
};
Selector selector(const Case& c, const std::string& s) {
    Selector r;
    if (s.size() < 4) fail(c, "bad selector " + s);
    r.type = layout::fourcc(s[0], s[1], s[2], s[3]);
    if (s.size() > 5) {
        const std::string rest = s.substr(5);
        const size_t colon = rest.find(':');
        r.channel = int(parse_u64(c, rest.substr(0, colon)));
        if (colon != std::string::npos) r.tile = int64_t(parse_u64(c, rest.substr(colon + 1)));
    }
    return r;
}
bool matches(const Selector& s, uint32_t type, uint8_t channel, uint32_t tile) {
    return s.type == type && (s.channel < 0 || s.channel == channel) && (s.tile < 0 || s.tile == int64_t(tile));
}

RawChunk& find_raw(const Case& c, std::vector<RawChunk>& chunks, const std::string& sel, size_t* index = nullptr) {
    const Selector s = selector(c, sel);
    for (size_t i = 0; i < chunks.size(); ++i)
        if (matches(s, chunks[i].type, chunks[i].channel, chunks[i].tile)) {
            if (index) *index = i;
            return chunks[i];
        }
    fail(c, "no chunk " + sel);
}
uint64_t find_entry(const Case& c, const std::vector<uint8_t>& f, const std::string& sel) {
    using namespace layout;
    const Selector s = selector(c, sel);
    const uint64_t io = bytes::u64(&f[header::index_offset]);
    const uint32_t n = bytes::u32(&f[header::chunk_count]);
    for (uint32_t i = 0; i < n; ++i) {
        const uint8_t* e = &f[size_t(io + uint64_t(i) * kEntryBytes)];
        if (matches(s, bytes::u32(e), e[entry::channel], bytes::u32(e + entry::tile))) return io + uint64_t(i) * kEntryBytes;
    }
    fail(c, "no index entry " + sel);
}

uint32_t header_field(const Case& c, const std::string& f) {
    using namespace layout::header;
    static const std::map<std::string, uint32_t> m = {{"version_major", version_major}, {"version_minor", version_minor}, {"kind", kind},
                                                      {"flags", flags}, {"file_bytes", file_bytes}, {"index_offset", index_offset},
                                                      {"chunk_count", chunk_count}, {"index_checksum", index_checksum},
                                                      {"reserved", reserved}, {"header_checksum", header_checksum}};
    auto it = m.find(f);
    if (it == m.end()) fail(c, "unknown header field " + f);
    return it->second;
}
uint32_t entry_field(const Case& c, const std::string& f) {
    using namespace layout::entry;
    static const std::map<std::string, uint32_t> m = {{"type", type}, {"channel", channel}, {"compression", compression}, {"flags", flags},
                                                      {"tile", tile}, {"checksum", checksum}, {"offset", offset},
                                                      {"stored_bytes", stored_bytes}, {"uncompressed_bytes", uncompressed_bytes}};
    auto it = m.find(f);
    if (it == m.end()) fail(c, "unknown entry field " + f);
    return it->second;
}

void need(const Case& c, const std::vector<std::string>& op, size_t n) {
    if (op.size() != n) fail(c, "'" + op[0] + "' takes " + std::to_string(n - 1) + " words");
}

void payload_op(const Case& c, std::vector<RawChunk>& chunks, const std::vector<std::string>& op) {
    if (op.size() < 3) fail(c, "chunk SEL OPERATION ...");
    size_t idx = 0;
    RawChunk& r = find_raw(c, chunks, op[1], &idx);
    const std::string& what = op[2];
    if (what == "set") {
        need(c, op, 6);
        put(c, r.payload, parse_u64(c, op[3]), op[4], op[5]);
    } else if (what == "resize") {
        need(c, op, 4);
        const std::string& v = op[3];
        const int64_t n = (v[0] == '+' || v[0] == '-') ? int64_t(r.payload.size()) + parse_i64(c, v) : int64_t(parse_u64(c, v));
        if (n < 0) fail(c, "negative size");
        r.payload.resize(size_t(n), 0);
    } else if (what == "drop") {
        chunks.erase(chunks.begin() + long(idx));
    } else if (what == "dup") {
        RawChunk copy = r;
        chunks.push_back(copy);
    } else if (what == "copy") {  // copy SRC LEN DST
        need(c, op, 6);
        const uint64_t src = parse_u64(c, op[3]), len = parse_u64(c, op[4]), dst = parse_u64(c, op[5]);
        if (src + len > r.payload.size() || dst + len > r.payload.size()) fail(c, "copy outside the payload");
        std::memmove(&r.payload[size_t(dst)], &r.payload[size_t(src)], size_t(len));
    } else if (what == "swap") {  // swap A B LEN
        need(c, op, 6);
        const uint64_t a = parse_u64(c, op[3]), b = parse_u64(c, op[4]), len = parse_u64(c, op[5]);
        if (a + len > r.payload.size() || b + len > r.payload.size()) fail(c, "swap outside the payload");
        for (uint64_t i = 0; i < len; ++i) std::swap(r.payload[size_t(a + i)], r.payload[size_t(b + i)]);
    } else if (what == "target") {  // target CH|- TILE|-
        need(c, op, 5);
        r.channel = op[3] == "-" ? layout::kNoChannel : uint8_t(parse_u64(c, op[3]));
        r.tile = op[4] == "-" ? layout::kNoTile : uint32_t(parse_u64(c, op[4]));
    } else if (what == "raw") {
        need(c, op, 3);
        r.may_compress = false;
    } else {
        fail(c, "unknown chunk operation " + what);
    }
}

std::vector<uint8_t> hex_bytes(const Case& c, const std::string& h) {
    std::vector<uint8_t> b;
    if (h == "-") return b;
    if (h.size() % 2) fail(c, "odd hex string");
    for (size_t i = 0; i < h.size(); i += 2) b.push_back(uint8_t(std::stoul(h.substr(i, 2), nullptr, 16)));
    return b;
}

}  // namespace

Suite parse_cases(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot read " + path);
    Suite s;
    int line_no = 0;
    for (std::string line; std::getline(in, line);) {
        ++line_no;
        const size_t hash = line.find('#');
        if (hash != std::string::npos) line = line.substr(0, hash);
        line = trim(line);
        if (line.empty()) continue;
        std::vector<std::string> parts;
        for (size_t a = 0, b; a <= line.size(); a = b + 1) {
            b = line.find(';', a);
            if (b == std::string::npos) b = line.size();
            const std::string p = trim(line.substr(a, b - a));
            if (!p.empty()) parts.push_back(p);
        }
        const std::vector<std::string> head = words(parts[0]);
        if (head[0] == "base") {
            if (head.size() < 3) throw std::runtime_error("cases.txt line " + std::to_string(line_no) + ": base NAME KIND key=value...");
            Base b{head[1], head[2], {}};
            for (size_t i = 3; i < head.size(); ++i) {
                const size_t eq = head[i].find('=');
                if (eq == std::string::npos) throw std::runtime_error("cases.txt line " + std::to_string(line_no) + ": expected key=value");
                b.params[head[i].substr(0, eq)] = head[i].substr(eq + 1);
            }
            s.bases.push_back(b);
        } else if (head[0] == "case") {
            if (head.size() != 3) throw std::runtime_error("cases.txt line " + std::to_string(line_no) + ": case NAME BASE ; op ; ... ; expect IDS");
            Case c;
            c.name = head[1];
            c.base = head[2];
            c.line = line_no;
            for (size_t i = 1; i < parts.size(); ++i) {
                std::vector<std::string> op = words(parts[i]);
                if (op[0] == "expect") {
                    for (size_t k = 1; k < op.size(); ++k) c.expect.push_back(int(parse_u64(c, op[k])));
                } else {
                    c.ops.push_back(op);
                }
            }
            s.cases.push_back(c);
        } else {
            throw std::runtime_error("cases.txt line " + std::to_string(line_no) + ": expected 'base' or 'case'");
        }
    }
    return s;
}

std::vector<uint8_t> build(const Suite& s, Case& c, const std::string& files_dir) {
    const Base* base = nullptr;
    for (const auto& b : s.bases)
        if (b.name == c.base) base = &b;
    if (!base) fail(c, "unknown base " + c.base);
    const bool material = base->kind == "material";
    std::vector<RawChunk> chunks;
    WriteOptions wo;
    pair_param(*base, "tiles", wo.tile_patches_x, wo.tile_patches_y, 8);
    const bool compress = str_param(*base, "compress", "no") == "yes";
    // encoding=layered: LAYL/LAYV streams (spec 6.8) in a 1.1 file; otherwise the v1.0 streams.
    const std::string encoding = str_param(*base, "encoding", "plain");
    if (encoding != "plain" && encoding != "layered") fail(c, "encoding is plain or layered");
    wo.streams = encoding == "layered" ? StreamEncoding::Layered : StreamEncoding::Plain;
    // drop=D (spec 6.10): layered values as LAYQ codes with D dropped bits, a 1.3 file.
    wo.value_drop_bits = unsigned(parse_u64(c, str_param(*base, "drop", "0")));
    if (wo.value_drop_bits > 10 || (wo.value_drop_bits && encoding != "layered")) fail(c, "drop is 0..10 and needs encoding=layered");
    // norm=f16 (spec 6.12): the normalisation as NRMH (f16 byte planes), a 1.4 file; norm=f32: NORM.
    const std::string norm = str_param(*base, "norm", "f32");
    if (norm != "f32" && norm != "f16") fail(c, "norm is f32 or f16");
    wo.norm_table = norm == "f16" ? NormTable::F16 : NormTable::F32;
    if (material) {
        const std::string ext = str_param(*base, "external", "");
        if (!ext.empty()) wo.external_ensemble = files_dir + "/" + ext + ".btfz";
        chunks = material_chunks(make_material(*base), wo);
    } else {
        chunks = ensemble_chunks(make_ensemble(*base));
    }
    // norm=f16 (spec 6.12): 1.4; chroma=ratio (spec 6.11) or drop=D (spec 6.10): 1.3; joint=R (spec 6.9): 1.2 whatever the streams;
    // layered streams alone: 1.1.
    const uint16_t minor = material && norm == "f16" && str_param(*base, "normalize", "yes") == "yes" ? layout::kVersionMinorNormHalf
                           : material && str_param(*base, "chroma", "yuv") == "ratio" ? layout::kVersionMinorChroma
                           : wo.value_drop_bits                    ? layout::kVersionMinorQuantised
                           : any_joint_param(*base)              ? layout::kVersionMinorJoint
                           : material && encoding == "layered" ? layout::kVersionMinorLayered
                                                               : layout::kVersionMinor;
    AssembleOptions ao{material ? layout::kKindMaterial : layout::kKindEnsemble, minor, compress, 19};
    std::vector<std::vector<std::string>> post;
    for (const auto& op : c.ops) {
        if (op[0] == "chunk") {
            payload_op(c, chunks, op);
        } else if (op[0] == "add") {  // add TYPE CH|- TILE|- HEX|-
            need(c, op, 5);
            if (op[1].size() != 4) fail(c, "chunk types have four characters");
            RawChunk r;
            r.type = layout::fourcc(op[1][0], op[1][1], op[1][2], op[1][3]);
            r.channel = op[2] == "-" ? layout::kNoChannel : uint8_t(parse_u64(c, op[2]));
            r.tile = op[3] == "-" ? layout::kNoTile : uint32_t(parse_u64(c, op[3]));
            r.payload = hex_bytes(c, op[4]);
            chunks.push_back(r);
        } else if (op[0] == "minor") {
            need(c, op, 2);
            ao.minor = uint16_t(parse_u64(c, op[1]));
        } else {
            post.push_back(op);
        }
    }
    std::vector<uint8_t> f = assemble(chunks, ao);
    std::string seal = "all";
    for (const auto& op : post) {
        using namespace layout;
        if (op[0] == "header") {  // header FIELD TYPE VALUE
            need(c, op, 4);
            put(c, f, header_field(c, op[1]), op[2], op[3]);
        } else if (op[0] == "entry") {  // entry SEL FIELD TYPE VALUE
            need(c, op, 5);
            put(c, f, find_entry(c, f, op[1]) + entry_field(c, op[2]), op[3], op[4]);
        } else if (op[0] == "byte") {  // byte SEL OFF TYPE VALUE: into the stored payload
            need(c, op, 5);
            const uint64_t e = find_entry(c, f, op[1]);
            put(c, f, bytes::u64(&f[size_t(e + entry::offset)]) + parse_u64(c, op[2]), op[3], op[4]);
        } else if (op[0] == "poke") {  // poke OFF TYPE VALUE
            need(c, op, 4);
            put(c, f, parse_u64(c, op[1]), op[2], op[3]);
        } else if (op[0] == "delete") {  // delete OFF N
            need(c, op, 3);
            const uint64_t off = parse_u64(c, op[1]), n = parse_u64(c, op[2]);
            if (off + n > f.size()) fail(c, "delete outside the file");
            f.erase(f.begin() + long(off), f.begin() + long(off + n));
        } else if (op[0] == "truncate") {  // truncate N (keep N bytes) or -N (drop N)
            need(c, op, 2);
            const int64_t v = parse_i64(c, op[1]);
            const int64_t n = op[1][0] == '-' ? int64_t(f.size()) + v : v;
            if (n < 0 || uint64_t(n) > f.size()) fail(c, "truncate outside the file");
            f.resize(size_t(n));
        } else if (op[0] == "append") {
            need(c, op, 2);
            f.resize(f.size() + size_t(parse_u64(c, op[1])), 0);
        } else if (op[0] == "shift") {  // shift SEL N: move a payload N bytes later (grows the file)
            need(c, op, 3);
            const uint64_t e = find_entry(c, f, op[1]);
            const uint64_t off = bytes::u64(&f[size_t(e + entry::offset)]), len = bytes::u64(&f[size_t(e + entry::stored_bytes)]);
            const uint64_t n = parse_u64(c, op[2]);
            const uint64_t end = std::max<uint64_t>(f.size(), off + n + len);
            std::vector<uint8_t> payload(f.begin() + long(off), f.begin() + long(off + len));
            f.resize(size_t(end), 0);
            std::fill(f.begin() + long(off), f.begin() + long(off + len), 0);
            std::copy(payload.begin(), payload.end(), f.begin() + long(off + n));
            bytes::set_u64(&f[size_t(e + entry::offset)], off + n);
            bytes::set_u64(&f[header::file_bytes], f.size());
        } else if (op[0] == "alias") {  // alias SEL1 SEL2: SEL1's payload offset := SEL2's
            need(c, op, 3);
            const uint64_t a = find_entry(c, f, op[1]), b = find_entry(c, f, op[2]);
            bytes::set_u64(&f[size_t(a + entry::offset)], bytes::u64(&f[size_t(b + entry::offset)]));
        } else if (op[0] == "seal") {
            need(c, op, 2);
            seal = op[1];
        } else {
            fail(c, "unknown operation " + op[0]);
        }
    }
    if (seal == "all") {
        reseal(f, true);
    } else if (seal == "index") {
        reseal(f, false);
    } else if (seal == "header") {
        if (f.size() >= layout::kHeaderBytes)
            bytes::set_u32(&f[layout::header::header_checksum], crc32c(f.data(), layout::header::header_checksum));
    } else if (seal != "none") {
        fail(c, "seal all|index|header|none");
    }
    c.compressed = false;
    if (f.size() >= layout::kHeaderBytes) {
        const uint64_t io = bytes::u64(&f[layout::header::index_offset]);
        const uint32_t n = bytes::u32(&f[layout::header::chunk_count]);
        for (uint32_t i = 0; i < n && io + uint64_t(i + 1) * layout::kEntryBytes <= f.size(); ++i)
            c.compressed |= f[size_t(io + uint64_t(i) * layout::kEntryBytes + layout::entry::compression)] == layout::kCompressionZstd;
    }
    return f;
}

}  // namespace btfz::conformance
