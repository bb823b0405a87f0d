// render (pipeline/render.hpp).
#include "btfz/pipeline/render.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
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
    if (shaped) {
        // One query per pixel that sees the lit surface; the rest stay black.
        const Vec3 L = world(base.light_dir), V = world(base.view_dir);
        const Vec3 up = std::fabs(V.z) > 0.999 ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
        const Vec3 right = normalized(cross(up, V)), cam_up = cross(V, right);
        const double half = 1.5, aspect = double(img_w) / img_h;  // the unit shapes fit in [-1.5, 1.5]
        std::vector<engine::TexelQuery> q;
        std::vector<uint64_t> pixel;
        for (uint32_t py = 0; py < img_h; ++py)
            for (uint32_t px = 0; px < img_w; ++px) {
                const double sx = ((px + 0.5) / img_w * 2 - 1) * half * std::max(1.0, aspect);
                const double sy = (1 - (py + 0.5) / img_h * 2) * half * std::max(1.0, 1 / aspect);
                const Vec3 o = (sx * right) + (sy * cam_up) + (10.0 * V);
                double u, v;
                Vec3 t, b, n;
                if (!hit(p.shape, o, -1.0 * V, u, v, t, b, n) || dot(L, n) <= 0 || dot(V, n) <= 0) continue;
                engine::TexelQuery e;
                e.x = std::min(m.width - 1, uint32_t(std::max(0.0, u * m.width)));
                e.y = std::min(m.height - 1, uint32_t(std::max(0.0, v * m.height)));
                e.light_dir = local(L, t, b, n);
                e.view_dir = local(V, t, b, n);
                q.push_back(e);
                pixel.push_back(uint64_t(py) * img_w + px);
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

ImageFigures image_figures(const std::vector<float>& decoded, const std::vector<float>& reference) {
    ImageFigures f;
    double sig = 0, err = 0, peak = 0;
    const size_t n = std::min(decoded.size(), reference.size());
    for (size_t i = 0; i < n; ++i) {
        const double r = reference[i], d = decoded[i];
        sig += r * r;
        err += (d - r) * (d - r);
        peak = std::max(peak, std::fabs(r));
    }
    f.snr_db = 10 * std::log10(sig / std::max(err, 1e-300));
    const double mse = err / double(std::max<size_t>(n, 1));
    f.rmse = std::sqrt(mse);
    f.psnr_db = 10 * std::log10(peak * peak / std::max(mse, 1e-300));
    return f;
}

}  // namespace btfz::pipeline
