// Synthetic BTFs: procedural mesostructure (heightfield + per-texel material) rendered per texel and
// per (light, view) with parallax/masking (the view ray's first hit on the heightfield) and soft
// self-shadowing (the light ray marched over the heightfield), GGX microfacet specular + Lambert.
// Everything is a pure function of (preset, seed, texel), so regions are computed independently.
#include "btfz/io/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "btfz/interp.hpp"
#include "btfz/io/directions.hpp"

namespace btfz::io {

// Material of one texel as a preset defines it; the normal comes from the height field.
struct Attr {
    float h = 0;
    float albedo[3] = {0, 0, 0};
    float f0[3] = {0.04f, 0.04f, 0.04f};
    float ax = 0.5f, ay = 0.5f;  // GGX roughness along the tangent / bitangent
    float tangent = 0;           // tangent azimuth (radians) of the anisotropy
};

struct SyntheticSource::Preset {
    const char* name;
    float amplitude;  // heights lie in [0, amplitude] texels
    void (*eval)(float x, float y, uint32_t seed, Attr& a);
};

namespace {
constexpr float kPi = 3.14159265358979f;

inline uint32_t hash3(int32_t x, int32_t y, uint32_t s) {
    uint32_t h = uint32_t(x) * 0x8da6b343u ^ uint32_t(y) * 0xd8163841u ^ (s + 0x9e3779b9u) * 0xcb1ab31fu;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return h;
}
inline float hash01(int32_t x, int32_t y, uint32_t s) { return float(hash3(x, y, s) >> 8) * (1.f / 16777216.f); }
inline float smooth(float t) { return t * t * (3 - 2 * t); }
inline float smoothstep(float a, float b, float x) { return smooth(std::clamp((x - a) / (b - a), 0.f, 1.f)); }

float value_noise(float x, float y, uint32_t s) {
    const float fx = std::floor(x), fy = std::floor(y);
    const int32_t ix = int32_t(fx), iy = int32_t(fy);
    const float tx = smooth(x - fx), ty = smooth(y - fy);
    const float a = hash01(ix, iy, s), b = hash01(ix + 1, iy, s);
    const float c = hash01(ix, iy + 1, s), d = hash01(ix + 1, iy + 1, s);
    return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}
// Fractal sum normalised to [0, 1].
float fbm(float x, float y, uint32_t s, int octaves) {
    float sum = 0, amp = 1, norm = 0;
    for (int o = 0; o < octaves; ++o) {
        sum += amp * value_noise(x, y, s + 101u * o);
        norm += amp;
        amp *= 0.5f; x *= 2.03f; y *= 2.03f;
    }
    return sum / norm;
}
struct Cell { float f1, f2; uint32_t id; };
// Worley noise: distances to the nearest and second nearest jittered cell point, nearest cell's id.
Cell worley(float x, float y, uint32_t s) {
    const int32_t ix = int32_t(std::floor(x)), iy = int32_t(std::floor(y));
    Cell c{1e9f, 1e9f, 0};
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            const int32_t cx = ix + dx, cy = iy + dy;
            const float px = cx + hash01(cx, cy, s), py = cy + hash01(cx, cy, s ^ 0x5bd1e995u);
            const float d = std::sqrt((px - x) * (px - x) + (py - y) * (py - y));
            if (d < c.f1) { c.f2 = c.f1; c.f1 = d; c.id = hash3(cx, cy, s + 7); }
            else if (d < c.f2) c.f2 = d;
        }
    return c;
}
inline void set3(float* d, float r, float g, float b) { d[0] = r; d[1] = g; d[2] = b; }

// Leather: Worley cells separated by grooves, fine grain, per-cell tone and gloss, isotropic.
void eval_leather(float x, float y, uint32_t s, Attr& a) {
    const Cell c = worley(x / 6.5f, y / 6.5f, s);
    const float ridge = smoothstep(0.f, 0.30f, c.f2 - c.f1);
    const float fine = fbm(x / 2.2f, y / 2.2f, s + 1, 3), big = fbm(x / 23.f, y / 23.f, s + 2, 2);
    const float amp = 2.5f;
    a.h = amp * std::clamp((0.75f * std::pow(ridge, 0.6f) + 0.25f * fine) * (0.8f + 0.2f * big), 0.f, 1.f);
    const float cv = float(c.id >> 8) * (1.f / 16777216.f);
    const float tone = (0.75f + 0.35f * cv) * (0.55f + 0.45f * ridge);
    set3(a.albedo, 0.36f * tone, 0.19f * tone, 0.10f * tone);
    set3(a.f0, 0.045f, 0.045f, 0.045f);
    a.ax = a.ay = 0.30f + 0.14f * cv;
}

// Plain-weave fabric: warp (along y) and weft (along x) threads over and under each other, gaps
// between threads, fibre streaks, anisotropic sheen along the top thread.
void eval_fabric(float x, float y, uint32_t s, Attr& a) {
    const float P = 8.f, amp = 3.f;
    const float u = x / P, v = y / P, iu = std::floor(u), iv = std::floor(v), fu = u - iu, fv = v - iv;
    auto prof = [](float t) { const float d = (t - 0.5f) / 0.42f; return std::sqrt(std::max(0.f, 1.f - d * d)); };
    const float warp = prof(fu) * (0.45f + 0.55f * (0.5f + 0.5f * std::sin(kPi * (v + iu))));
    const float weft = prof(fv) * (0.45f + 0.55f * (0.5f - 0.5f * std::sin(kPi * (u + iv))));
    const bool warp_top = warp >= weft;
    const float fibre = warp_top ? value_noise(x / 0.9f, y / 6.f, s) : value_noise(x / 6.f, y / 0.9f, s + 1);
    const float top = std::max(warp, weft);
    a.h = amp * std::clamp(top * (0.92f + 0.08f * fibre), 0.f, 1.f);
    const float var = 0.85f + 0.25f * hash01(warp_top ? int32_t(iu) : int32_t(iv), warp_top ? 0 : 1, s + 3);
    const float t = var * (0.75f + 0.35f * fibre) * (top > 0 ? 1.f : 0.3f);
    if (warp_top) set3(a.albedo, 0.55f * t, 0.07f * t, 0.09f * t);
    else set3(a.albedo, 0.75f * t, 0.68f * t, 0.52f * t);
    set3(a.f0, 0.04f, 0.04f, 0.04f);
    a.ax = 0.22f;  // along the thread
    a.ay = 0.65f;
    a.tangent = warp_top ? kPi / 2 : 0.f;
}

// Brushed metal: streaks along x with a strongly anisotropic, tinted specular and almost no diffuse
// light; a few engraved diagonal grooves give it shadows.
void eval_brushed_metal(float x, float y, uint32_t s, Attr& a) {
    const float amp = 2.f;
    const float brush = 0.6f * value_noise(x / 30.f, y / 0.6f, s) + 0.4f * value_noise(x / 9.f, y / 0.35f, s + 1);
    const float w = (x + 0.6f * y) / 21.f;
    const float dist = std::abs(w - std::floor(w) - 0.5f) * 21.f / std::sqrt(1.36f);
    const float groove = 1.f - smoothstep(0.9f, 1.8f, dist);
    a.h = amp * std::clamp(0.9f + 0.1f * brush - 0.85f * groove, 0.f, 1.f);
    set3(a.albedo, 0.02f, 0.02f, 0.02f);
    const float g = 1.f - 0.45f * groove;
    set3(a.f0, 0.93f * g, 0.78f * g, 0.60f * g);
    a.ax = 0.05f + 0.35f * groove;  // along the brush direction (x)
    a.ay = 0.28f + 0.12f * groove;
    a.tangent = 0;
}

// Rough stone: large-scale relief with deep pits in some Worley cells, speckled grey albedo that
// darkens toward the bottom of cavities, very rough.
void eval_stone(float x, float y, uint32_t s, Attr& a) {
    const float amp = 7.f;
    const float base = fbm(x / 14.f, y / 14.f, s, 5), fine = fbm(x / 3.f, y / 3.f, s + 1, 2);
    const Cell c = worley(x / 9.f, y / 9.f, s + 3);
    const float cv = float(c.id >> 8) * (1.f / 16777216.f);
    const float pit = cv > 0.35f ? (1.f - smoothstep(0.12f, 0.42f, c.f1)) * (0.6f + 0.4f * cv) : 0.f;
    const float hn = std::clamp(0.30f + 0.55f * base + 0.1f * fine - 0.9f * pit, 0.f, 1.f);
    a.h = amp * hn;
    float t = (0.65f + 0.5f * value_noise(x / 1.7f, y / 1.7f, s + 5)) * (0.45f + 0.55f * hn);
    if (hash01(int32_t(std::floor(x)), int32_t(std::floor(y)), s + 9) > 0.97f) t = 1.6f;  // mica specks
    set3(a.albedo, 0.50f * t, 0.47f * t, 0.42f * t);
    set3(a.f0, 0.035f, 0.035f, 0.035f);
    a.ax = a.ay = 0.75f;
}

const SyntheticSource::Preset kPresets[] = {
    {"leather", 2.5f, eval_leather},
    {"fabric", 3.f, eval_fabric},
    {"brushed_metal", 2.f, eval_brushed_metal},
    {"stone", 7.f, eval_stone},
};

// The material at integer texel (x, y) of a source whose pattern is `scale` times the preset's.
void eval_attr(const SyntheticSource::Preset& p, double scale, int64_t x, int64_t y, uint32_t seed, Attr& a) {
    if (scale == 1) {  // the preset's own size: the same floats as before the scale existed
        p.eval(float(x), float(y), seed, a);
        return;
    }
    p.eval(float(double(x) / scale), float(double(y) / scale), seed, a);
}

std::string format_scale(double s) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", s);
    return buf;
}

uint32_t fold_seed(uint64_t seed, const char* name) {
    uint32_t h = uint32_t(seed) ^ uint32_t(seed >> 32) * 0x27d4eb2du;
    for (const char* c = name; *c; ++c) h = (h ^ uint8_t(*c)) * 0x01000193u;
    return h;
}

// Horizontal march limits: directions are clamped to 85 degrees so margins stay finite.
inline float tan_clamped(float theta) { return std::tan(std::min(theta, 85.f * kPi / 180.f)); }

// The neighbourhood of a rendered region: material attributes at integer texels, the normal from
// central differences, and a lazily filled soft-shadow value per (light, texel).
struct Tile {
    int64_t ox = 0, oy = 0;
    int32_t w = 0, h = 0;
    std::vector<Attr> attr;
    std::vector<float> n;  // 3 per texel

    const Attr& at(int32_t i, int32_t j) const { return attr[size_t(j) * w + i]; }
    float height_local(int32_t i, int32_t j) const {
        i = std::clamp(i, 0, w - 1);
        j = std::clamp(j, 0, h - 1);
        return attr[size_t(j) * w + i].h;
    }
    // Bilinear height at a point in image coordinates. The integer part is split off before the tile
    // origin is subtracted, so results are bit-identical whichever tile a texel is rendered in.
    float height(float x, float y) const {
        const float fx = std::floor(x), fy = std::floor(y);
        const int32_t i = int32_t(int64_t(fx) - ox), j = int32_t(int64_t(fy) - oy);
        const float tx = x - fx, ty = y - fy;
        const float a = height_local(i, j), b = height_local(i + 1, j);
        const float c = height_local(i, j + 1), d = height_local(i + 1, j + 1);
        return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
    }
};

float soft_shadow(const Tile& t, float x, float y, float z, const float l[3], float amp) {
    const float sin_t = std::sqrt(l[0] * l[0] + l[1] * l[1]);
    if (sin_t < 1e-4f || l[2] <= 0) return l[2] > 0 ? 1.f : 0.f;
    const float step = 0.5f;                      // horizontal texels per step
    const float dx = l[0] / sin_t * step, dy = l[1] / sin_t * step, dz = l[2] / sin_t * step;
    float worst = 1e9f;
    float px = x, py = y, pz = z + 0.05f, dist = 0;
    for (int k = 0; k < 4096; ++k) {
        px += dx; py += dy; pz += dz; dist += step;
        if (pz > amp) break;
        // Penumbra widens with distance to the occluder, like an area light.
        worst = std::min(worst, (pz - t.height(px, py)) / (0.2f + 0.1f * dist));
        if (worst < -1.f) return 0.f;
    }
    return std::clamp(0.5f + 0.5f * worst, 0.f, 1.f);
}

// Anisotropic GGX with height-correlated Smith masking and Schlick Fresnel, plus Lambert, in the
// local frame (n, t, b) of the surface point a view ray hit. Everything that depends only on the
// point and the view is prepared once; eval() is the per-light part.
struct LocalShading {
    const Attr* a;
    float n[3], t[3], b[3], v[3];
    float nv, lambda_v;

    LocalShading(const Attr& attr, const float normal[3], const float view[3]) : a(&attr) {
        for (int i = 0; i < 3; ++i) { n[i] = normal[i]; v[i] = view[i]; }
        t[0] = std::cos(a->tangent); t[1] = std::sin(a->tangent); t[2] = 0;
        const float tn = dot(t, n);
        for (int i = 0; i < 3; ++i) t[i] -= tn * n[i];
        const float tl = 1.f / std::sqrt(dot(t, t));
        for (float& c : t) c *= tl;
        b[0] = n[1] * t[2] - n[2] * t[1]; b[1] = n[2] * t[0] - n[0] * t[2]; b[2] = n[0] * t[1] - n[1] * t[0];
        nv = dot(n, v);
        lambda_v = nv > 1e-3f ? lambda(v, nv) : 0.f;
    }
    static float dot(const float* x, const float* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; }
    float lambda(const float w[3], float wn) const {
        const float wx = dot(w, t) * a->ax, wy = dot(w, b) * a->ay;
        return 0.5f * (std::sqrt(1.f + (wx * wx + wy * wy) / (wn * wn)) - 1.f);
    }
    // BRDF * cos(theta_l) for light direction l.
    void eval(const float l[3], float out[3]) const {
        const float nl = dot(n, l);
        if (nl <= 0) { out[0] = out[1] = out[2] = 0; return; }
        float spec[3] = {0, 0, 0};
        if (nv > 1e-3f) {
            float hv[3] = {l[0] + v[0], l[1] + v[1], l[2] + v[2]};
            const float hl = 1.f / std::sqrt(dot(hv, hv));
            for (float& c : hv) c *= hl;
            const float hx = dot(hv, t) / a->ax, hy = dot(hv, b) / a->ay, hz = dot(hv, n);
            const float q = hx * hx + hy * hy + hz * hz;
            const float D = 1.f / (kPi * a->ax * a->ay * q * q);
            const float G = 1.f / (1.f + lambda(l, nl) + lambda_v);
            const float m = 1.f - std::max(0.f, dot(l, hv)), m2 = m * m, s5 = m2 * m2 * m;
            const float k = D * G / (4.f * nl * nv);
            for (int c = 0; c < 3; ++c) spec[c] = (a->f0[c] + (1.f - a->f0[c]) * s5) * k;
        }
        for (int c = 0; c < 3; ++c) out[c] = (a->albedo[c] / kPi + spec[c]) * nl;
    }
};
}  // namespace

const std::vector<std::string>& synthetic_presets() {
    static const std::vector<std::string> names = [] {
        std::vector<std::string> v;
        for (const auto& p : kPresets) v.push_back(p.name);
        return v;
    }();
    return names;
}

SyntheticSource::SyntheticSource(SynthParams p) : p_(std::move(p)), preset_(nullptr) {
    for (const auto& q : kPresets)
        if (p_.preset == q.name) preset_ = &q;
    if (!preset_) {
        std::string list;
        for (const auto& q : kPresets) list += std::string(list.empty() ? "" : ", ") + q.name;
        throw std::runtime_error("synth: unknown preset '" + p_.preset + "' (known: " + list + ")");
    }
    if (p_.width == 0 || p_.height == 0) throw std::runtime_error("synth: size must be at least 1 x 1 texels");
    if (!(p_.scale >= kSynthScaleMin && p_.scale <= kSynthScaleMax))  // also NaN
        throw std::runtime_error("synth: scale must be a finite number in [0.25, 16]");
    validate_directions(p_.lights, "synth: light directions");
    validate_directions(p_.views, "synth: view directions");
}
SyntheticSource::~SyntheticSource() = default;

std::string SyntheticSource::describe() const {
    return "synth:" + p_.preset + " " + std::to_string(p_.width) + "x" + std::to_string(p_.height) + " texels, " +
           std::to_string(p_.lights.size()) + " lights x " + std::to_string(p_.views.size()) + " views, seed " +
           std::to_string(p_.seed) + (p_.scale != 1 ? ", scale " + format_scale(p_.scale) : "");
}

float SyntheticSource::amplitude() const { return preset_->amplitude; }

float SyntheticSource::surface_height(int64_t x, int64_t y) const {
    Attr a;
    eval_attr(*preset_, p_.scale, x, y, fold_seed(p_.seed, preset_->name), a);
    return a.h;
}

void SyntheticSource::read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const {
    std::vector<uint32_t> ls(p_.lights.size()), vs(p_.views.size());
    for (uint32_t i = 0; i < ls.size(); ++i) ls[i] = i;
    for (uint32_t i = 0; i < vs.size(); ++i) vs[i] = i;
    render(x0, y0, w, h, ls, vs, out);
}

void SyntheticSource::read_image(uint32_t l, uint32_t v, float* out) const {
    if (l >= p_.lights.size() || v >= p_.views.size()) throw std::runtime_error("synth: light/view index out of range");
    // Bands of rows keep the tile (and its shadow cache) small for any image size.
    const uint32_t band = 32;
    std::vector<float> buf;
    for (uint32_t y = 0; y < p_.height; y += band) {
        const uint32_t bh = std::min(band, p_.height - y);
        buf.resize(size_t(3) * p_.width * bh);
        render(0, y, p_.width, bh, {l}, {v}, buf.data());
        for (int c = 0; c < 3; ++c)
            std::copy(buf.begin() + size_t(c) * p_.width * bh, buf.begin() + size_t(c + 1) * p_.width * bh,
                      out + (size_t(c) * p_.height + y) * p_.width);
    }
}

void SyntheticSource::render(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& ls,
                             const std::vector<uint32_t>& vs, float* out) const {
    const float amp = preset_->amplitude, zref = 0.5f * amp;
    const uint32_t seed = fold_seed(p_.seed, preset_->name);
    const int64_t W = p_.width, H = p_.height;
    const int64_t cx0 = std::clamp<int64_t>(x0, 0, W - 1), cx1 = std::clamp<int64_t>(x0 + int64_t(w) - 1, 0, W - 1);
    const int64_t cy0 = std::clamp<int64_t>(y0, 0, H - 1), cy1 = std::clamp<int64_t>(y0 + int64_t(h) - 1, 0, H - 1);

    float tan_l = 0, tan_v = 0;
    for (uint32_t l : ls) tan_l = std::max(tan_l, tan_clamped(p_.lights[l].theta));
    for (uint32_t v : vs) tan_v = std::max(tan_v, tan_clamped(p_.views[v].theta));
    // View hits lie within zref * tan(theta_v) of the texel; shadow rays travel amp * tan(theta_l).
    const int64_t margin = int64_t(std::ceil(zref * tan_v + amp * tan_l)) + 3;

    Tile t;
    t.ox = cx0 - margin;
    t.oy = cy0 - margin;
    t.w = int32_t(cx1 - cx0 + 1 + 2 * margin);
    t.h = int32_t(cy1 - cy0 + 1 + 2 * margin);
    t.attr.resize(size_t(t.w) * t.h);
    for (int32_t j = 0; j < t.h; ++j)
        for (int32_t i = 0; i < t.w; ++i) eval_attr(*preset_, p_.scale, t.ox + i, t.oy + j, seed, t.attr[size_t(j) * t.w + i]);
    t.n.resize(size_t(3) * t.w * t.h);
    for (int32_t j = 0; j < t.h; ++j)
        for (int32_t i = 0; i < t.w; ++i) {
            const float gx = 0.5f * (t.height_local(i + 1, j) - t.height_local(i - 1, j));
            const float gy = 0.5f * (t.height_local(i, j + 1) - t.height_local(i, j - 1));
            const float inv = 1.f / std::sqrt(gx * gx + gy * gy + 1.f);
            float* n = &t.n[(size_t(j) * t.w + i) * 3];
            n[0] = -gx * inv; n[1] = -gy * inv; n[2] = inv;
        }

    std::vector<std::array<float, 3>> L(ls.size());
    for (size_t i = 0; i < ls.size(); ++i) direction_to_vector(p_.lights[ls[i]], L[i].data());
    // Soft shadow of each tile texel toward each light, computed on first use (-1 = not yet).
    std::vector<float> vis(p_.shadows ? ls.size() * t.w * t.h : 0, -1.f);
    auto visibility = [&](size_t li, int32_t i, int32_t j) {
        i = std::clamp(i, 0, t.w - 1);
        j = std::clamp(j, 0, t.h - 1);
        float& s = vis[(li * t.h + j) * t.w + i];
        if (s < 0) s = soft_shadow(t, float(t.ox + i), float(t.oy + j), t.at(i, j).h, L[li].data(), amp);
        return s;
    };

    const size_t nLs = ls.size(), nVs = vs.size(), plane = size_t(w) * h;
    // Per view: the hit point of every output texel first, then light by light over the texels, so
    // the output is written contiguously and the shadow cache is walked locally.
    struct Hit {
        LocalShading shading;
        float wgt[4];
        int32_t ci[4], cj[4];
    };
    std::vector<Hit> hits;
    hits.reserve(plane);
    for (size_t vi = 0; vi < nVs; ++vi) {
        float V[3];
        direction_to_vector(p_.views[vs[vi]], V);
        const float sin_v = std::sqrt(V[0] * V[0] + V[1] * V[1]);
        hits.clear();
        for (uint32_t ty = 0; ty < h; ++ty)
            for (uint32_t tx = 0; tx < w; ++tx) {
                const int64_t cx = std::clamp<int64_t>(x0 + tx, 0, W - 1), cy = std::clamp<int64_t>(y0 + ty, 0, H - 1);
                // Masking / parallax: the pixel shows the first surface point along the view ray that
                // crosses the reference plane z = zref above the texel.
                float hx = float(cx), hy = float(cy);
                if (sin_v > 1e-4f) {
                    const float step = 0.5f / sin_v;
                    float s = (amp - zref) / V[2], s_end = -zref / V[2];
                    float prev_s = s, prev_f = amp - t.height(hx + s * V[0], hy + s * V[1]);
                    float hit = s_end;
                    for (s -= step;; s -= step) {
                        if (s < s_end) s = s_end;
                        const float f = zref + s * V[2] - t.height(float(cx) + s * V[0], float(cy) + s * V[1]);
                        if (f <= 0) {
                            hit = prev_f > 0 ? prev_s - (prev_s - s) * prev_f / (prev_f - f) : s;
                            break;
                        }
                        prev_s = s; prev_f = f;
                        if (s <= s_end) break;
                    }
                    hx = float(cx) + hit * V[0];
                    hy = float(cy) + hit * V[1];
                }
                const float flx = std::floor(hx), fly = std::floor(hy);
                const int32_t i = std::clamp(int32_t(int64_t(flx) - t.ox), 0, t.w - 2);
                const int32_t j = std::clamp(int32_t(int64_t(fly) - t.oy), 0, t.h - 2);
                const float fx = std::clamp(hx - flx, 0.f, 1.f), fy = std::clamp(hy - fly, 0.f, 1.f);
                const float wgt[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
                const int32_t ci[4] = {i, i + 1, i, i + 1}, cj[4] = {j, j, j + 1, j + 1};
                float n[3] = {0, 0, 0};
                for (int k = 0; k < 4; ++k)
                    for (int c = 0; c < 3; ++c) n[c] += wgt[k] * t.n[(size_t(cj[k]) * t.w + ci[k]) * 3 + c];
                const float nn = 1.f / std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
                for (float& c : n) c *= nn;
                const Attr& a = t.at(fx < 0.5f ? i : i + 1, fy < 0.5f ? j : j + 1);  // material: nearest texel
                hits.push_back(Hit{LocalShading(a, n, V), {wgt[0], wgt[1], wgt[2], wgt[3]},
                                   {ci[0], ci[1], ci[2], ci[3]}, {cj[0], cj[1], cj[2], cj[3]}});
            }
        for (size_t li = 0; li < nLs; ++li) {
            float* o[3];
            for (int c = 0; c < 3; ++c) o[c] = out + ((size_t(c) * nVs + vi) * nLs + li) * plane;
            for (size_t q = 0; q < plane; ++q) {
                const Hit& hq = hits[q];
                float rgb[3];
                hq.shading.eval(L[li].data(), rgb);
                float s = 1.f;
                if (p_.shadows && (rgb[0] > 0 || rgb[1] > 0 || rgb[2] > 0)) {
                    s = 0;
                    for (int k = 0; k < 4; ++k) s += hq.wgt[k] * visibility(li, hq.ci[k], hq.cj[k]);
                }
                for (int c = 0; c < 3; ++c) o[c][q] = rgb[c] * s;
            }
        }
    }
}

}  // namespace btfz::io
