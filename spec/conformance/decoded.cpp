// Decoded-value vectors (decoded/NAME.txt): queries on the valid materials with the expected
// values, so a third-party decoder can check its decoding, not only its parsing (README.md here).
//   decoded-generate FILES_DIR OUT_DIR   writes the vectors from the C API's evaluator
//   decoded-check FILES_DIR VECTORS_DIR  every vector within its tolerance, both through the C API
//                                        and through the from-spec evaluator below
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/btfz.h"

namespace fs = std::filesystem;

namespace {

// The valid materials of the suite (valid_ensemble is an ensemble: nothing to decode).
const char* const kMaterials[] = {"valid_tiny", "valid_tiled_zstd", "valid_sparse_edge_tiles", "valid_rgb_unnormalised",
                                  "valid_external", "valid_layered", "valid_layered_zstd"};

// Tolerance of every value v: |decoded - v| <= kRelative |v| + kAbsolute. fp32 decoders differ in
// summation order and in exp/atan2 by a few ulp per term; the engine's GPU decode stays within
// 2.2e-5 relative of the CPU evaluator on the suite's materials.
const double kRelative = 1e-4, kAbsolute = 1e-6;

uint64_t splitmix(uint64_t& s) {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
float unit(uint64_t& s) { return float(splitmix(s) >> 40) / float(1ull << 24); }

void check_rc(int r, const std::string& what) {
    if (r != BTFZ_OK) throw std::runtime_error(what + ": " + btfz_result_name(r) + ": " + btfz_error_message());
}

struct Handle {
    btfz_file* f = nullptr;
    explicit Handle(const fs::path& p) { check_rc(btfz_open_file(p.string().c_str(), nullptr, &f), p.string()); }
    ~Handle() { btfz_close(f); }
};

// ---- A decoder written from spec sections 6.3, 6.6 and 8 alone, in double, on the raw streams ----
struct SpecDecoder {
    btfz_info in{};
    std::vector<const uint8_t*> memb, first, loc, val;
    std::vector<const uint16_t*> dict;
    std::vector<char> names;
    const float *mean = nullptr, *stddev = nullptr;
    std::vector<double> dirs[2][3];  // unit vectors of the light (0) and view (1) tables

    explicit SpecDecoder(btfz_file* f) {
        btfz_get_info(f, &in);
        for (uint32_t c = 0; c < in.channel_count; ++c) {
            const void* p[4];
            uint64_t n;
            check_rc(btfz_get_stream(f, c, BTFZ_STREAM_MEMBERSHIP, &p[0], &n), "membership");
            check_rc(btfz_get_stream(f, c, BTFZ_STREAM_FIRST, &p[1], &n), "first");
            check_rc(btfz_get_stream(f, c, BTFZ_STREAM_LOCATIONS, &p[2], &n), "locations");
            check_rc(btfz_get_stream(f, c, BTFZ_STREAM_VALUES, &p[3], &n), "values");
            memb.push_back(static_cast<const uint8_t*>(p[0]));
            first.push_back(static_cast<const uint8_t*>(p[1]));
            loc.push_back(static_cast<const uint8_t*>(p[2]));
            val.push_back(static_cast<const uint8_t*>(p[3]));
            const uint16_t* d;
            check_rc(btfz_get_dictionary(f, c, &d, &n), "dictionary");
            dict.push_back(d);
            btfz_channel_info ci;
            check_rc(btfz_get_channel(f, c, &ci), "channel");
            names.push_back(ci.name);
        }
        uint64_t n;
        check_rc(btfz_get_normalization(f, &mean, &stddev, &n), "normalisation");
        for (int t = 0; t < 2; ++t)
            for (uint32_t i = 0; i < (t ? in.view_count : in.light_count); ++i) {
                float th, ph;
                check_rc(btfz_get_direction(f, t, i, &th, &ph), "direction");
                dirs[t][0].push_back(std::sin(double(th)) * std::cos(double(ph)));
                dirs[t][1].push_back(std::sin(double(th)) * std::sin(double(ph)));
                dirs[t][2].push_back(std::cos(double(th)));
            }
    }
    static double half(uint16_t h) {  // IEEE binary16
        const int e = (h >> 10) & 31, m = h & 1023;
        const double s = (h & 0x8000) ? -1 : 1;
        if (e == 0) return s * std::ldexp(m, -24);
        if (e == 31) return m ? NAN : s * INFINITY;
        return s * std::ldexp(m | 1024, e - 25);
    }
    static uint32_t u32(const uint8_t* p) { return p[0] | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }
    // Spec 8.1: normalised value of channel c.
    double value(uint32_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
        const uint32_t m1 = in.m1, m2 = in.m2, nL = in.light_count, nV = in.view_count, K = in.K;
        const uint32_t p = x / m1 + in.patches_x * (y / m2), k = memb[c][p];
        // Spec 6.3: all mode-1 matrices, then modes 2, 3, 4, each column-major: U[row r, atom a] = M[a n + r].
        const uint64_t o1 = uint64_t(k) * m1 * m1, o2 = uint64_t(K) * m1 * m1 + uint64_t(k) * m2 * m2,
                       o3 = uint64_t(K) * (m1 * m1 + m2 * m2) + uint64_t(k) * nL * nL,
                       o4 = uint64_t(K) * (m1 * m1 + m2 * m2 + uint64_t(nL) * nL) + uint64_t(k) * nV * nV;
        double sum = 0;
        for (uint32_t q = u32(first[c] + 4 * p); q < u32(first[c] + 4 * (p + 1)); ++q) {
            const uint8_t* b = loc[c] + 3 * uint64_t(q);
            const uint32_t idx = b[0] | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16;  // i1 + m1 (i2 + m2 (l + nL v))
            const uint32_t l1 = idx % m1, l2 = idx / m1 % m2, l3 = idx / (m1 * m2) % nL, l4 = idx / (m1 * m2 * nL);
            const uint16_t s = uint16_t(val[c][2 * uint64_t(q)] | val[c][2 * uint64_t(q) + 1] << 8);
            sum += half(s) * half(dict[c][o1 + l1 * m1 + x % m1]) * half(dict[c][o2 + l2 * m2 + y % m2]) *
                   half(dict[c][o3 + uint64_t(l3) * nL + l]) * half(dict[c][o4 + uint64_t(l4) * nV + v]);
        }
        return sum;
    }
    // Spec 8.2 step 1.
    double denorm(uint32_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
        const uint64_t j = l + uint64_t(in.light_count) * v;
        const double X = value(c, x, y, l, v);
        return mean ? mean[j] + stddev[j] * X : X;
    }
    // Spec 8.2 steps 2 and 3 on log-space channels in slot order (Y, U, V or R, G, B; absent 0).
    void to_rgb(const double ch[3], double rgb[3]) const {
        if (in.preprocess_flags & 2u) {
            rgb[0] = ch[0] + 1.13983 * ch[2];
            rgb[1] = ch[0] - 0.39465 * ch[1] - 0.58060 * ch[2];
            rgb[2] = ch[0] + 2.03211 * ch[1];
        } else {
            for (int k = 0; k < 3; ++k) rgb[k] = ch[k];
        }
        if (in.preprocess_flags & 1u)
            for (int k = 0; k < 3; ++k) rgb[k] = std::exp(rgb[k]) - in.log_epsilon;
    }
    int slot(uint32_t c) const {
        const char* order = (in.preprocess_flags & 2u) ? "YUV" : "RGB";
        return int(std::strchr(order, names[c]) - order);
    }
    void sampled(uint32_t x, uint32_t y, uint32_t l, uint32_t v, double rgb[3]) const {
        double ch[3] = {0, 0, 0};
        for (uint32_t c = 0; c < in.channel_count; ++c) ch[slot(c)] = denorm(c, x, y, l, v);
        to_rgb(ch, rgb);
    }
    // Spec 8.3: nearest two by largest dot product (ties to the lower index), weights from angles.
    void nearest(int t, double th, double ph, uint32_t idx[2], double w[2]) const {
        const double d[3] = {std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)};
        const size_t n = dirs[t][0].size();
        double best[2] = {-2, -2};
        idx[0] = idx[1] = 0;
        for (uint32_t i = 0; i < n; ++i) {
            const double dot = d[0] * dirs[t][0][i] + d[1] * dirs[t][1][i] + d[2] * dirs[t][2][i];
            if (dot > best[0]) {
                best[1] = best[0]; idx[1] = idx[0];
                best[0] = dot; idx[0] = i;
            } else if (dot > best[1]) {
                best[1] = dot; idx[1] = i;
            }
        }
        w[0] = 1;
        w[1] = 0;
        if (n < 2) {
            idx[1] = idx[0];
            return;
        }
        double a[2];
        for (int k = 0; k < 2; ++k) {
            const double tx = dirs[t][0][idx[k]], ty = dirs[t][1][idx[k]], tz = dirs[t][2][idx[k]];
            const double cx = d[1] * tz - d[2] * ty, cy = d[2] * tx - d[0] * tz, cz = d[0] * ty - d[1] * tx;
            a[k] = std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), best[k]);
        }
        if (a[0] + a[1] > 0) {
            w[0] = a[1] / (a[0] + a[1]);
            w[1] = a[0] / (a[0] + a[1]);
        }
    }
    void direction(uint32_t x, uint32_t y, double lt, double lp, double vt, double vp, double rgb[3]) const {
        uint32_t li[2], vi[2];
        double wl[2], wv[2];
        nearest(0, lt, lp, li, wl);
        nearest(1, vt, vp, vi, wv);
        double ch[3] = {0, 0, 0};
        for (uint32_t c = 0; c < in.channel_count; ++c)
            for (int a = 0; a < 2; ++a)
                for (int b = 0; b < 2; ++b)
                    if (wl[a] * wv[b] != 0) ch[slot(c)] += wl[a] * wv[b] * denorm(c, x, y, li[a], vi[b]);
        to_rgb(ch, rgb);
    }
};

// Queries of one material: corners and random texels, random directions and exact table entries.
struct Query {
    std::string kind;  // "sampled", "direction", "channel"
    uint32_t x = 0, y = 0, l = 0, v = 0, c = 0;
    float lt = 0, lp = 0, vt = 0, vp = 0;
};
std::vector<Query> queries(btfz_file* f) {
    btfz_info in;
    btfz_get_info(f, &in);
    std::vector<Query> q;
    uint64_t s = 0x62746a7aull + in.width * 131 + in.height;
    const uint32_t cx[4] = {0, in.width - 1, 0, in.width - 1}, cy[4] = {0, 0, in.height - 1, in.height - 1};
    for (int i = 0; i < 16; ++i) {
        Query a;
        a.kind = "sampled";
        a.x = i < 4 ? cx[i] : uint32_t(splitmix(s) % in.width);
        a.y = i < 4 ? cy[i] : uint32_t(splitmix(s) % in.height);
        a.l = uint32_t(splitmix(s) % in.light_count);
        a.v = uint32_t(splitmix(s) % in.view_count);
        q.push_back(a);
    }
    for (int i = 0; i < 16; ++i) {
        Query a;
        a.kind = "direction";
        a.x = uint32_t(splitmix(s) % in.width);
        a.y = uint32_t(splitmix(s) % in.height);
        if (i < 4) {  // exactly a sampled pair: weights (1, 0)
            btfz_get_direction(f, 0, uint32_t(splitmix(s) % in.light_count), &a.lt, &a.lp);
            btfz_get_direction(f, 1, uint32_t(splitmix(s) % in.view_count), &a.vt, &a.vp);
        } else {
            a.lt = 1.4f * unit(s);
            a.lp = 6.2f * unit(s) - 3.1f;
            a.vt = 1.4f * unit(s);
            a.vp = 6.2f * unit(s) - 3.1f;
        }
        q.push_back(a);
    }
    for (uint32_t c = 0; c < in.channel_count; ++c)
        for (int i = 0; i < 4; ++i) {
            Query a;
            a.kind = "channel";
            a.c = c;
            a.x = uint32_t(splitmix(s) % in.width);
            a.y = uint32_t(splitmix(s) % in.height);
            a.l = uint32_t(splitmix(s) % in.light_count);
            a.v = uint32_t(splitmix(s) % in.view_count);
            q.push_back(a);
        }
    return q;
}

// Evaluates a query through the C API: 3 values (rgb) or 1 (channel).
std::vector<float> api(btfz_file* f, const Query& q) {
    std::vector<float> r(3, 0.f);
    if (q.kind == "sampled") check_rc(btfz_eval_sampled(f, q.x, q.y, q.l, q.v, r.data()), "eval_sampled");
    else if (q.kind == "direction") check_rc(btfz_eval_direction(f, q.x, q.y, q.lt, q.lp, q.vt, q.vp, r.data()), "eval_direction");
    else {
        r.resize(1);
        check_rc(btfz_eval_channel(f, q.c, q.x, q.y, q.l, q.v, r.data()), "eval_channel");
    }
    return r;
}
std::vector<double> spec(const SpecDecoder& d, const Query& q) {
    std::vector<double> r(3, 0.0);
    if (q.kind == "sampled") d.sampled(q.x, q.y, q.l, q.v, r.data());
    else if (q.kind == "direction") d.direction(q.x, q.y, q.lt, q.lp, q.vt, q.vp, r.data());
    else r = {d.value(q.c, q.x, q.y, q.l, q.v)};
    return r;
}

std::string line_of(const Query& q, const std::vector<float>& v) {
    char b[512];
    if (q.kind == "sampled") std::snprintf(b, sizeof b, "sampled %u %u %u %u", q.x, q.y, q.l, q.v);
    else if (q.kind == "direction") std::snprintf(b, sizeof b, "direction %u %u %.9g %.9g %.9g %.9g", q.x, q.y, q.lt, q.lp, q.vt, q.vp);
    else std::snprintf(b, sizeof b, "channel %u %u %u %u %u", q.c, q.x, q.y, q.l, q.v);
    std::string s = b;
    for (float x : v) {
        std::snprintf(b, sizeof b, " %.9g", x);
        s += b;
    }
    return s;
}

bool within(double got, double want) { return std::fabs(got - want) <= kRelative * std::fabs(want) + kAbsolute; }

}  // namespace

int decoded_generate(const std::string& files, const std::string& out) {
    fs::create_directories(out);
    for (const char* name : kMaterials) {
        Handle h(fs::path(files) / (std::string(name) + ".btfz"));
        std::ostringstream s;
        s << "# " << name << ".btfz: decoded values (spec section 8). One query per line:\n"
          << "#   sampled X Y L V R G B                      linear RGB at sampled light L, view V (8.1, 8.2)\n"
          << "#   direction X Y LT LP VT VP R G B            linear RGB at directions in radians (8.3)\n"
          << "#   channel C X Y L V VALUE                    channel C's normalised value (8.1)\n"
          << "# A decoder passes when every value is within |got - want| <= R |want| + A.\n"
          << "tolerance " << kRelative << " " << kAbsolute << "\n";
        for (const Query& q : queries(h.f)) s << line_of(q, api(h.f, q)) << "\n";
        std::ofstream(fs::path(out) / (std::string(name) + ".txt"), std::ios::binary) << s.str();
    }
    std::printf("decoded vectors of %zu materials written to %s\n", sizeof kMaterials / sizeof *kMaterials, out.c_str());
    return 0;
}

int decoded_check(const std::string& files, const std::string& vectors) {
    int failures = 0, checked = 0;
    for (const char* name : kMaterials) {
        const fs::path vp = fs::path(vectors) / (std::string(name) + ".txt");
        std::ifstream in(vp);
        if (!in) {
            std::printf("FAIL %s: missing\n", vp.string().c_str());
            ++failures;
            continue;
        }
        Handle h(fs::path(files) / (std::string(name) + ".btfz"));
        const SpecDecoder d(h.f);
        double rel = -1, abs_ = -1;
        std::string line;
        int lineno = 0;
        while (std::getline(in, line)) {
            ++lineno;
            if (line.empty() || line[0] == '#') continue;
            std::istringstream ls(line);
            Query q;
            ls >> q.kind;
            if (q.kind == "tolerance") {
                ls >> rel >> abs_;
                continue;
            }
            if (q.kind == "sampled") ls >> q.x >> q.y >> q.l >> q.v;
            else if (q.kind == "direction") ls >> q.x >> q.y >> q.lt >> q.lp >> q.vt >> q.vp;
            else if (q.kind == "channel") ls >> q.c >> q.x >> q.y >> q.l >> q.v;
            else {
                std::printf("FAIL %s:%d: unknown query '%s'\n", vp.string().c_str(), lineno, q.kind.c_str());
                ++failures;
                continue;
            }
            std::vector<double> want;
            double x;
            while (ls >> x) want.push_back(x);
            const size_t n = q.kind == "channel" ? 1 : 3;
            if (!ls.eof() || want.size() != n || rel != kRelative || abs_ != kAbsolute) {
                std::printf("FAIL %s:%d: malformed line or tolerance\n", vp.string().c_str(), lineno);
                ++failures;
                continue;
            }
            const std::vector<float> a = api(h.f, q);
            const std::vector<double> b = spec(d, q);
            for (size_t k = 0; k < n; ++k) {
                ++checked;
                if (!within(a[k], want[k]) || !within(b[k], want[k])) {
                    std::printf("FAIL %s:%d value %zu: expected %.9g, C API %.9g, from-spec decoder %.9g\n", vp.string().c_str(),
                                lineno, k, want[k], a[k], b[k]);
                    ++failures;
                }
            }
        }
    }
    std::printf("%d decoded values checked (C API and from-spec decoder), %d outside the tolerance\n", checked, failures);
    return failures || checked == 0 ? 1 : 0;
}
