// render (pipeline/render.hpp).
#include "btfz/pipeline/render.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/interp.hpp"
#include "btfz/io/source.hpp"
#include "btfz/pipeline/pipeline.hpp"

namespace btfz::pipeline {

namespace {

// --shape: an orthographic camera looking along -view_dir at a unit plane, sphere or cylinder lit
// by a distant light from light_dir (both in the world frame, z up). Each pixel finds its surface
// point, texture coordinates (u, v in [0, 1], the texture once over the surface) and local frame
// (tangent, bitangent, normal), turns the light and view into that frame (theta from the normal,
// phi from the tangent) and evaluates the BTF there with Eq. 1's interpolation. Pixels that miss,
// or where the light or the camera is below the surface, stay black. No cosine factor is added to
// the BTF value.
struct Vec3 {
    double x, y, z;
};
Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
Vec3 normalized(Vec3 a) { return (1 / std::sqrt(dot(a, a))) * a; }
Vec3 world(Direction d) { return {std::sin(d.theta) * std::cos(d.phi), std::sin(d.theta) * std::sin(d.phi), std::cos(d.theta)}; }

// Surface hit of the ray o + t d (t > 0, nearest): texture coordinates and frame; false on a miss.
bool hit(const std::string& shape, Vec3 o, Vec3 d, double& u, double& v, Vec3& t, Vec3& b, Vec3& n) {
    if (shape == "plane") {  // z = 0, |x|, |y| <= 1
        if (std::fabs(d.z) < 1e-12) return false;
        const double s = -o.z / d.z;
        const Vec3 p = o + s * d;
        if (s <= 0 || std::fabs(p.x) > 1 || std::fabs(p.y) > 1) return false;
        u = (p.x + 1) / 2;
        v = (1 - p.y) / 2;  // texel rows go down the image
        t = {1, 0, 0};
        b = {0, 1, 0};  // n x t, as on the curved shapes; texel rows run along -b
        n = {0, 0, 1};
        return true;
    }
    Vec3 p;
    if (shape == "sphere") {  // |p| = 1
        const double B = dot(o, d), C = dot(o, o) - 1, disc = B * B - C;
        if (disc < 0) return false;
        const double s = -B - std::sqrt(disc);
        if (s <= 0) return false;
        p = o + s * d;
        n = p;
    } else {  // cylinder: x^2 + y^2 = 1, |z| <= 1
        const double A = d.x * d.x + d.y * d.y, B = o.x * d.x + o.y * d.y, C = o.x * o.x + o.y * o.y - 1;
        if (A < 1e-12 || B * B - A * C < 0) return false;
        const double s = (-B - std::sqrt(B * B - A * C)) / A;
        p = o + s * d;
        if (s <= 0 || std::fabs(p.z) > 1) return false;
        n = {p.x, p.y, 0};
    }
    n = normalized(n);
    const double r = std::hypot(p.x, p.y);
    t = r > 1e-9 ? Vec3{-p.y / r, p.x / r, 0} : Vec3{1, 0, 0};  // along increasing longitude
    b = cross(n, t);
    u = std::atan2(p.y, p.x) / (2 * M_PI) + 0.5;
    v = shape == "sphere" ? std::acos(std::clamp(p.z, -1.0, 1.0)) / M_PI : (1 - p.z) / 2;
    return true;
}

// Direction of world vector w in the frame (t, b, n).
Direction local(Vec3 w, Vec3 t, Vec3 b, Vec3 n) {
    const double x = dot(w, t), y = dot(w, b), z = std::clamp(dot(w, n), -1.0, 1.0);
    double phi = std::atan2(y, x);
    if (phi < 0) phi += 2 * M_PI;
    return Direction{float(std::acos(z)), float(phi)};
}

// One pixel that sees the lit surface: its texel of a tex_w x tex_h texture and the light and view
// in the surface's local frame.
struct PixelQuery {
    uint32_t x, y;
    Direction light, view;
    uint64_t pixel;
};
std::vector<PixelQuery> shape_queries(const RenderParams& p, uint32_t tex_w, uint32_t tex_h) {
    const uint32_t img_w = p.width, img_h = p.height;
    const Vec3 L = world(p.light_dir), V = world(p.view_dir);
    const Vec3 up = std::fabs(V.z) > 0.999 ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
    const Vec3 right = normalized(cross(up, V)), cam_up = cross(V, right);
    const double half = 1.5, aspect = double(img_w) / img_h;  // the unit shapes fit in [-1.5, 1.5]
    std::vector<PixelQuery> q;
    for (uint32_t py = 0; py < img_h; ++py)
        for (uint32_t px = 0; px < img_w; ++px) {
            const double sx = ((px + 0.5) / img_w * 2 - 1) * half * std::max(1.0, aspect);
            const double sy = (1 - (py + 0.5) / img_h * 2) * half * std::max(1.0, 1 / aspect);
            const Vec3 o = (sx * right) + (sy * cam_up) + (10.0 * V);
            double u, v;
            Vec3 t, b, n;
            if (!hit(p.shape, o, -1.0 * V, u, v, t, b, n) || dot(L, n) <= 0 || dot(V, n) <= 0) continue;
            PixelQuery e;
            e.x = std::min(tex_w - 1, uint32_t(std::max(0.0, u * tex_w)));
            e.y = std::min(tex_h - 1, uint32_t(std::max(0.0, v * tex_h)));
            e.light = local(L, t, b, n);
            e.view = local(V, t, b, n);
            e.pixel = uint64_t(py) * img_w + px;
            q.push_back(e);
        }
    return q;
}

std::string mib(uint64_t bytes) {
    if (bytes < (1 << 20)) return std::to_string(bytes) + " bytes";
    char b[32];
    std::snprintf(b, sizeof b, "%.1f MiB", double(bytes) / (1 << 20));
    return b;
}
}  // namespace

void RenderParams::validate() const {
    if (!shape.empty() && shape != "plane" && shape != "sphere" && shape != "cylinder")
        throw ParamError("shape", "{shape} '" + shape + "': plane, sphere or cylinder");
    if (!shape.empty() && sampled)
        throw ParamError("shape", "{shape} takes {light_dir} and {view_dir} (world frame, z up)");
    if (width < 1 || height < 1 || width > 8192 || height > 8192)
        throw ParamError("size", "{size} " + std::to_string(width) + "x" + std::to_string(height) + ": each 1..8192");
    for (const Direction* d : {&light_dir, &view_dir})
        if (!sampled && !(d->theta >= 0 && d->theta <= float(M_PI / 2) + 1e-6f) )
            throw ParamError(d == &light_dir ? "light_dir" : "view_dir",
                             std::string("{") + (d == &light_dir ? "light_dir" : "view_dir") + "}: theta must be 0..90 degrees");
}

void check_crop(uint32_t width, uint32_t height, uint32_t x0, uint32_t y0, uint32_t w, uint32_t h) {
    if (w < 1 || h < 1 || x0 >= width || y0 >= height || w > width - x0 || h > height - y0)
        throw ParamError("crop", "{crop} " + std::to_string(x0) + "," + std::to_string(y0) + "," + std::to_string(w) +
                                     "," + std::to_string(h) + " is not a non-empty window inside the " +
                                     std::to_string(width) + " x " + std::to_string(height) + " image");
}

RenderResult crop(const RenderResult& r, uint32_t x0, uint32_t y0, uint32_t w, uint32_t h) {
    check_crop(r.width, r.height, x0, y0, w, h);
    const uint64_t plane = uint64_t(r.width) * r.height;
    if (r.rgb.size() != 3 * plane || (!r.covered.empty() && r.covered.size() != plane))
        throw std::logic_error("crop: the render's planes do not match its size");
    RenderResult o;
    o.width = w;
    o.height = h;
    o.source_pairs = r.source_pairs;
    o.rgb.resize(3 * uint64_t(w) * h);
    if (!r.covered.empty()) o.covered.resize(uint64_t(w) * h);
    for (uint32_t y = 0; y < h; ++y) {
        const uint64_t from = uint64_t(y0 + y) * r.width + x0, to = uint64_t(y) * w;
        for (int c = 0; c < 3; ++c)
            std::copy_n(r.rgb.begin() + c * plane + from, w, o.rgb.begin() + c * uint64_t(w) * h + to);
        if (!r.covered.empty()) std::copy_n(r.covered.begin() + from, w, o.covered.begin() + to);
    }
    return o;
}

RenderResult render(const Material& m, const RenderParams& p) {
    p.validate();
    const Evaluator ev(m);
    if (!ev.has_rgb()) {
        std::string names;
        for (const auto& c : m.channels) names += std::string(" ") + c.name;
        throw InputError("the material has channels" + names + " only; RGB needs all three (use btfz export --channel)");
    }
    engine::TexelQuery base;
    if (p.sampled) {
        if (p.light >= m.lights.size())
            throw ParamError("light", "{light} " + std::to_string(p.light) + " outside 0.." + std::to_string(m.lights.size() - 1));
        if (p.view >= m.views.size())
            throw ParamError("view", "{view} " + std::to_string(p.view) + " outside 0.." + std::to_string(m.views.size() - 1));
        base.light = p.light;
        base.view = p.view;
    } else {
        base.light_dir = p.light_dir;
        base.view_dir = p.view_dir;
    }
    const bool shaped = !p.shape.empty();
    RenderResult res;
    res.width = shaped ? p.width : m.width;
    res.height = shaped ? p.height : m.height;
    const uint32_t img_w = res.width, img_h = res.height;
    const uint64_t texels = uint64_t(img_w) * img_h;
    std::vector<float> rgb(texels * 3, 0.f);  // interleaved, as the decoders return it
    // The CPU evaluator with cpu or where the backend is the native one (no Vulkan GPU).
    std::unique_ptr<engine::Backend> dev;
    if (!p.cpu) dev = std::make_unique<engine::Backend>(p.device);
    res.covered.assign(texels, shaped ? 0 : 1);
    if (shaped) {
        // One query per pixel that sees the lit surface; the rest stay black.
        std::vector<engine::TexelQuery> q;
        std::vector<uint64_t> pixel;
        for (const PixelQuery& s : shape_queries(p, m.width, m.height)) {
            engine::TexelQuery e;
            e.x = s.x;
            e.y = s.y;
            e.light_dir = s.light;
            e.view_dir = s.view;
            q.push_back(e);
            pixel.push_back(s.pixel);
            res.covered[s.pixel] = 1;
        }
        if (!dev || dev->is_native()) {
            for (size_t i = 0; i < q.size(); ++i) ev.rgb_at(q[i].x, q[i].y, q[i].light_dir, q[i].view_dir, &rgb[3 * pixel[i]]);
        } else {
            engine::GpuDecoder dec(*dev->vulkan(), m);
            for (size_t i0 = 0; i0 < q.size(); i0 += 65536) {
                const std::vector<engine::TexelQuery> part(q.begin() + i0, q.begin() + std::min(q.size(), i0 + 65536));
                const auto r = dec.rgb(part);
                for (size_t i = 0; i < part.size(); ++i)
                    for (int c = 0; c < 3; ++c) rgb[3 * pixel[i0 + i] + c] = r[3 * i + c];
            }
        }
    } else if (!dev || dev->is_native()) {
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x) {
                float c[3];
                if (p.sampled) ev.rgb(x, y, base.light, base.view, c);
                else ev.rgb_at(x, y, base.light_dir, base.view_dir, c);
                for (int i = 0; i < 3; ++i) rgb[3 * (uint64_t(y) * m.width + x) + i] = c[i];
            }
    } else {
        engine::GpuDecoder dec(*dev->vulkan(), m);
        std::vector<engine::TexelQuery> q;
        const uint32_t rows = std::max<uint32_t>(1, 65536 / std::max<uint32_t>(1, m.width));
        for (uint32_t y0 = 0; y0 < m.height; y0 += rows) {
            q.clear();
            for (uint32_t y = y0; y < std::min(m.height, y0 + rows); ++y)
                for (uint32_t x = 0; x < m.width; ++x) {
                    engine::TexelQuery t = base;
                    t.x = x;
                    t.y = y;
                    q.push_back(t);
                }
            const auto r = p.sampled ? dec.rgb_sampled(q) : dec.rgb(q);
            std::copy(r.begin(), r.end(), rgb.begin() + 3 * uint64_t(y0) * m.width);
        }
    }
    res.rgb.resize(texels * 3);
    for (uint64_t t = 0; t < texels; ++t)
        for (int c = 0; c < 3; ++c) res.rgb[c * texels + t] = rgb[3 * t + c];
    return res;
}

SourceEvaluator::SourceEvaluator(const io::Source& src, const Preprocess& pre, uint64_t max_cache_bytes)
    : src_(src), log_(pre.log), eps_(pre.log_epsilon), max_bytes_(max_cache_bytes), w_(src.width()), h_(src.height()),
      nL_(uint32_t(src.lights().size())), lvec_(direction_vectors(src.lights())), vvec_(direction_vectors(src.views())) {
    if (!src.has_rgb()) throw InputError(src.describe() + ": no RGB to render (channels U and V only)");
    if (lvec_.empty() || vvec_.empty()) throw InputError(src.describe() + ": no light or view directions");
}

const float* SourceEvaluator::image(uint32_t l, uint32_t v) {
    const uint64_t key = l + uint64_t(nL_) * v;
    auto it = cache_.find(key);
    if (it != cache_.end()) return it->second.data();
    if ((cache_.size() + 1) * image_bytes() > max_bytes_)
        throw InputError(src_.describe() + ": evaluating the source needs more than " + std::to_string(cache_.size()) + " light/view images of " +
                         std::to_string(w_) + "x" + std::to_string(h_) + " texels (" + mib(image_bytes()) + " each) in memory, above the limit of " +
                         mib(max_bytes_));
    std::vector<float> img(size_t(3) * w_ * h_);
    src_.read_image(l, v, img.data());
    return cache_.emplace(key, std::move(img)).first->second.data();
}

void SourceEvaluator::rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]) {
    if (x >= w_ || y >= h_) throw std::out_of_range("btfz: texel index");
    if (l >= nL_ || v >= vvec_.size()) throw std::out_of_range("btfz: light or view index");
    const float* img = image(l, v);
    for (int c = 0; c < 3; ++c) out[c] = img[(uint64_t(c) * h_ + y) * w_ + x];
}

std::vector<std::pair<uint32_t, uint32_t>> SourceEvaluator::pairs_at(Direction light, Direction view) const {
    const AngularPair pl = nearest_two(lvec_, light), pv = nearest_two(vvec_, view);
    std::vector<std::pair<uint32_t, uint32_t>> out;
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            const std::pair<uint32_t, uint32_t> lv{pl.index[a], pv.index[b]};
            if (pl.weight[a] * pv.weight[b] != 0.f && std::find(out.begin(), out.end(), lv) == out.end()) out.push_back(lv);
        }
    return out;
}

void SourceEvaluator::rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]) {
    if (x >= w_ || y >= h_) throw std::out_of_range("btfz: texel index");
    const AngularPair pl = nearest_two(lvec_, light), pv = nearest_two(vvec_, view);
    float c[3] = {0, 0, 0};
    const uint64_t plane = uint64_t(w_) * h_, at = uint64_t(y) * w_ + x;
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            const float w = pl.weight[a] * pv.weight[b];
            if (w == 0.f) continue;
            const float* img = image(pl.index[a], pv.index[b]);
            for (int k = 0; k < 3; ++k) {
                const float t = img[k * plane + at];
                // log(rgb + epsilon), as the compressor's pre-processing; a value at or below
                // -epsilon (none in a reflectance) is held at the smallest float instead of NaN.
                c[k] += w * (log_ ? std::log(std::max(t + eps_, std::numeric_limits<float>::min())) : t);
            }
        }
    for (int k = 0; k < 3; ++k) out[k] = log_ ? std::exp(c[k]) - eps_ : c[k];
}

RenderResult render_source(const io::Source& src, const Preprocess& pre, const RenderParams& p) {
    p.validate();
    SourceEvaluator ev(src, pre, p.source_cache_bytes);
    const bool shaped = !p.shape.empty();
    RenderResult res;
    res.width = shaped ? p.width : src.width();
    res.height = shaped ? p.height : src.height();
    const uint64_t texels = uint64_t(res.width) * res.height;
    res.rgb.assign(texels * 3, 0.f);
    res.covered.assign(texels, shaped ? 0 : 1);
    if (p.sampled) {
        if (p.light >= src.lights().size())
            throw ParamError("light", "{light} " + std::to_string(p.light) + " outside 0.." + std::to_string(src.lights().size() - 1));
        if (p.view >= src.views().size())
            throw ParamError("view", "{view} " + std::to_string(p.view) + " outside 0.." + std::to_string(src.views().size() - 1));
        src.read_image(p.light, p.view, res.rgb.data());
        res.source_pairs = 1;
        return res;
    }
    std::vector<PixelQuery> q;
    if (shaped) {
        q = shape_queries(p, src.width(), src.height());
    } else {
        q.reserve(texels);
        for (uint32_t y = 0; y < src.height(); ++y)
            for (uint32_t x = 0; x < src.width(); ++x) q.push_back(PixelQuery{x, y, p.light_dir, p.view_dir, uint64_t(y) * src.width() + x});
    }
    // Every pair the render reads, counted before any is read: refused at once when they do not fit.
    std::vector<uint64_t> keys;
    Direction last_l{-1, -1}, last_v{-1, -1};
    for (const PixelQuery& e : q) {
        if (e.light.theta == last_l.theta && e.light.phi == last_l.phi && e.view.theta == last_v.theta && e.view.phi == last_v.phi) continue;
        last_l = e.light;
        last_v = e.view;
        for (const auto& lv : ev.pairs_at(e.light, e.view)) keys.push_back(lv.first + uint64_t(src.lights().size()) * lv.second);
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    if (uint64_t(keys.size()) * ev.image_bytes() > p.source_cache_bytes)
        throw InputError(src.describe() + ": this render reads " + std::to_string(keys.size()) + " light/view images of " +
                         std::to_string(src.width()) + "x" + std::to_string(src.height()) + " texels (" + mib(keys.size() * ev.image_bytes()) +
                         "), above the limit of " + mib(p.source_cache_bytes) + " for the source (fewer directions: a plane, or a smaller source)");
    for (const PixelQuery& e : q) {
        float c[3];
        ev.rgb_at(e.x, e.y, e.light, e.view, c);
        for (int k = 0; k < 3; ++k) res.rgb[k * texels + e.pixel] = c[k];
        res.covered[e.pixel] = 1;
    }
    res.source_pairs = ev.cached_pairs();
    return res;
}

ImageFigures image_figures(const std::vector<float>& decoded, const std::vector<float>& reference, const std::vector<uint8_t>* covered) {
    ImageFigures f;
    double sig = 0, err = 0, peak = 0;
    size_t n = std::min(decoded.size(), reference.size()), counted = 0;
    const size_t plane = n / 3;
    if (covered && covered->size() != plane) covered = nullptr;
    for (size_t i = 0; i < n; ++i) {
        if (covered && !(*covered)[i % plane]) continue;
        ++counted;
        const double r = reference[i], d = decoded[i];
        sig += r * r;
        err += (d - r) * (d - r);
        peak = std::max(peak, std::fabs(r));
    }
    f.snr_db = 10 * std::log10(sig / std::max(err, 1e-300));
    n = counted;
    const double mse = err / double(std::max<size_t>(n, 1));
    f.rmse = std::sqrt(mse);
    f.psnr_db = 10 * std::log10(peak * peak / std::max(mse, 1e-300));
    return f;
}

}  // namespace btfz::pipeline
