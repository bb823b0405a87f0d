// btfz render: decode a .btfz image on the device (sampled or arbitrary directions, Eq. 1) to EXR,
// optionally beside its source with an error map and SNR.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "btfz/engine/context.hpp"
#include "btfz/engine/backend.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/source.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "picture.hpp"

namespace btfz::cmd {

namespace {
const char* kHelp =
    "btfz render FILE.btfz --out IMAGE.exr|IMAGE.png (--light L --view V | --light-dir T,P --view-dir T,P)\n"
    "             [--compare SRC [--error-map ERR.exr|ERR.png] [--side-by-side]] [--png] [--exposure E]\n"
    "             [--cpu] [--device SEL] [--json] [--quiet]\n"
    "  --light/--view        sampled direction indices into the file's tables\n"
    "  --light-dir/--view-dir  any directions, theta,phi in degrees (Eq. 1 angular interpolation)\n"
    "  --out X.png (or --png) a tone-mapped 8-bit sRGB PNG: linear RGB times the exposure, clipped\n"
    "                        to 1; default exposure maps the 99.5th percentile to 1. Else a float EXR.\n"
    "  --compare SRC         also read the source at the same sampled pair: prints SNR, PSNR (peak =\n"
    "                        the source image's largest value) and RMSE; checked before anything is\n"
    "                        written. --error-map writes |decoded - source| (EXR, or a PNG heatmap)\n"
    "  --side-by-side        --out PNG = original | decoded | error heatmap (black, red, yellow, white\n"
    "                        at the printed error scale) with its colour bar\n"
    "  --shape plane|sphere|cylinder [--size 256x256]  an orthographic camera along -view-dir at a\n"
    "                        unit shape lit from --light-dir (world frame, z up); each pixel evaluates\n"
    "                        the BTF (Eq. 1) at its texture coordinates in its local frame; no cosine\n"
    "                        is added; pixels that miss or face away from the light or camera are black\n"
    "  --cpu                 decode with the CPU evaluator instead of the GPU\n"
    "  --json                only a JSON object on stdout (out, size, pair, snr_db, psnr_db, rmse)\n";

Direction parse_dir(const std::string& flag, const std::string& v) {
    double t, p;
    char extra;
    if (std::sscanf(v.c_str(), "%lf,%lf%c", &t, &p, &extra) != 2 || !(t >= 0 && t <= 90))
        throw cli::UsageError("--" + flag + " '" + v + "': expected THETA,PHI in degrees, 0 <= theta <= 90");
    return Direction{float(t * M_PI / 180), float(p * M_PI / 180)};
}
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

int render(const Argv& argv) {
    cli::Args a(argv, {"help", "cpu", "json", "quiet", "png", "side-by-side"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "light", "view", "light-dir", "view-dir", "compare", "error-map", "cpu", "device",
                  "json", "quiet", "png", "side-by-side", "exposure", "shape", "size"});
    if (a.positional().size() != 1) throw cli::UsageError("expected one .btfz file");
    const std::string file = a.positional()[0], out = a.need("out");
    const std::string compare = a.get("compare"), error_map = a.get("error-map");
    cli::check_out(out, {file, compare});
    if (a.has("error-map")) {
        cli::check_out(error_map, {file, compare}, "--error-map");
        if (cli::same_file(error_map, out)) throw cli::UsageError("--error-map and --out name the same file");
        if (!a.has("compare")) throw cli::UsageError("--error-map needs --compare SRC");
    }
    const bool side = a.has("side-by-side");
    const bool png = a.has("png") || is_png_path(out) || side;
    if (png && !is_png_path(out))
        throw cli::UsageError("--out " + out + ": " + (side ? "--side-by-side" : "--png") + " writes a PNG; name it .png");
    if (side && !a.has("compare")) throw cli::UsageError("--side-by-side needs --compare SRC (the original)");
    const double exposure_opt = a.get_double("exposure", 0);
    if (a.has("exposure") && !(exposure_opt > 0 && std::isfinite(exposure_opt)))
        throw cli::UsageError("--exposure must be a positive number");
    if (a.has("exposure") && !png) throw cli::UsageError("--exposure applies to PNG output (--out X.png)");
    const bool sampled = a.has("light") || a.has("view");
    if (sampled == (a.has("light-dir") || a.has("view-dir")))
        throw cli::UsageError("give either --light and --view, or --light-dir and --view-dir");
    if (a.has("compare") && !sampled) throw cli::UsageError("--compare needs sampled --light and --view");
    const std::string shape = a.get("shape");
    if (a.has("shape") && shape != "plane" && shape != "sphere" && shape != "cylinder")
        throw cli::UsageError("--shape '" + shape + "': plane, sphere or cylinder");
    if (a.has("shape") && (sampled || a.has("compare")))
        throw cli::UsageError("--shape takes --light-dir and --view-dir (world frame, z up) and no --compare");
    if (a.has("size") && !a.has("shape")) throw cli::UsageError("--size goes with --shape");
    uint32_t out_w = 256, out_h = 256;
    if (a.has("size")) {
        if (std::sscanf(a.get("size").c_str(), "%ux%u", &out_w, &out_h) != 2 || out_w < 1 || out_h < 1 || out_w > 8192 || out_h > 8192)
            throw cli::UsageError("--size '" + a.get("size") + "': expected WxH, each 1..8192");
    }
    const bool json = a.has("json"), quiet = a.has("quiet") || json;

    // Every input is read and checked before any work and before anything is written (issue 11,
    // defect 3: a failed compare must not leave the render behind).
    if (const std::string why = cli::not_regular_file(file); !why.empty()) throw IoError(why);
    const Material m = read_material(file);
    const Evaluator ev(m);
    if (!ev.has_rgb()) {
        std::string names;
        for (const auto& c : m.channels) names += std::string(" ") + c.name;
        throw cli::InputError(file + " has channels" + names + " only; RGB needs all three (use btfz export --channel)");
    }
    engine::TexelQuery base;
    if (sampled) {
        const long long l = a.get_int("light", -1), v = a.get_int("view", -1);
        if (l < 0 || l >= (long long)m.lights.size())
            throw cli::UsageError("--light " + a.get("light") + " outside 0.." + std::to_string(m.lights.size() - 1));
        if (v < 0 || v >= (long long)m.views.size())
            throw cli::UsageError("--view " + a.get("view") + " outside 0.." + std::to_string(m.views.size() - 1));
        base.light = uint32_t(l);
        base.view = uint32_t(v);
    } else {
        base.light_dir = parse_dir("light-dir", a.need("light-dir"));
        base.view_dir = parse_dir("view-dir", a.need("view-dir"));
    }
    const bool shaped = a.has("shape");
    const uint32_t img_w = shaped ? out_w : m.width, img_h = shaped ? out_h : m.height;
    const uint64_t texels = uint64_t(img_w) * img_h;
    std::vector<float> ref;  // planar R, G, B of the source at the same pair
    std::string ref_name;
    if (a.has("compare")) {
        if (const std::string why = cli::unreadable_source(compare); !why.empty()) throw IoError(why);
        auto src = io::open_source(compare);
        if (src->width() != m.width || src->height() != m.height || src->lights().size() != m.lights.size() ||
            src->views().size() != m.views.size())
            throw cli::InputError(compare + ": " + std::to_string(src->width()) + "x" + std::to_string(src->height()) + " texels, " +
                                  std::to_string(src->lights().size()) + " x " + std::to_string(src->views().size()) +
                                  " directions; " + file + " has " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                                  ", " + std::to_string(m.lights.size()) + " x " + std::to_string(m.views.size()));
        ref.resize(texels * 3);
        src->read_image(base.light, base.view, ref.data());
        ref_name = src->describe();
    }

    std::vector<float> rgb(texels * 3, 0.f);  // interleaved, as the decoders return it
    // The CPU evaluator with --cpu or where the backend is the native one (no Vulkan GPU).
    std::unique_ptr<engine::Backend> dev;
    if (!a.has("cpu")) dev = std::make_unique<engine::Backend>(a.get("device"));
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
                if (!hit(shape, o, -1.0 * V, u, v, t, b, n) || dot(L, n) <= 0 || dot(V, n) <= 0) continue;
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
                if (sampled) ev.rgb(x, y, base.light, base.view, c);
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
            const auto r = sampled ? dec.rgb_sampled(q) : dec.rgb(q);
            std::copy(r.begin(), r.end(), rgb.begin() + 3 * uint64_t(y0) * m.width);
        }
    }
    io::ExrImage img;
    img.width = img_w;
    img.height = img_h;
    img.channels = {"R", "G", "B"};
    img.data.resize(texels * 3);
    for (uint64_t t = 0; t < texels; ++t)
        for (int c = 0; c < 3; ++c) img.data[c * texels + t] = rgb[3 * t + c];

    // Figures against the source: SNR and RMSE as before; PSNR with the source image's largest value
    // as the peak (linear RGB).
    double snr = 0, rmse = 0, psnr = 0;
    float err_scale = 0;
    if (!ref.empty()) {
        double sig = 0, err = 0, peak = 0;
        for (uint64_t i = 0; i < texels * 3; ++i) {
            const double r = ref[i], d = img.data[i];
            sig += r * r;
            err += (d - r) * (d - r);
            peak = std::max(peak, std::fabs(r));
        }
        snr = 10 * std::log10(sig / std::max(err, 1e-300));
        const double mse = err / double(texels * 3);
        rmse = std::sqrt(mse);
        psnr = 10 * std::log10(peak * peak / std::max(mse, 1e-300));
    }
    // The original sets the exposure of every panel so they compare like for like.
    const float exposure = a.has("exposure") ? float(exposure_opt)
                                             : auto_exposure(ref.empty() ? img.data.data() : ref.data(), texels);
    if (side) {
        // original | decoded | |decoded - original| heatmap with its colour bar; each panel scaled up
        // to at least 256 pixels high so small materials can be seen.
        const uint32_t k = std::max<uint32_t>(1, std::min<uint32_t>(16, (256 + m.height - 1) / m.height));
        const Picture orig = upscale(tone_map(ref.data(), m.width, m.height, exposure), k);
        const Picture dec = upscale(tone_map(img.data.data(), m.width, m.height, exposure), k);
        const Picture heat = upscale(error_heatmap(img.data.data(), ref.data(), m.width, m.height, err_scale), k);
        const uint32_t gap = 4, bar_w = std::max<uint32_t>(8, orig.width / 16);
        Picture sheet(3 * orig.width + bar_w + 3 * gap, orig.height, 64);
        sheet.paste(orig, 0, 0);
        sheet.paste(dec, orig.width + gap, 0);
        sheet.paste(heat, 2 * (orig.width + gap), 0);
        sheet.paste(colour_bar(bar_w, orig.height), 3 * (orig.width + gap), 0);
        write_png(out, sheet);
    } else if (png) {
        write_png(out, tone_map(img.data.data(), img_w, img_h, exposure));
    } else {
        io::write_exr(out, img);
    }
    if (a.has("error-map")) {
        io::ExrImage e = img;
        for (uint64_t i = 0; i < texels * 3; ++i) e.data[i] = std::fabs(img.data[i] - ref[i]);
        if (is_png_path(error_map)) {
            float s = err_scale;
            write_png(error_map, error_heatmap(img.data.data(), ref.data(), m.width, m.height, s));
            err_scale = s;
        } else {
            io::write_exr(error_map, e);
        }
    }
    const std::string pair = sampled ? "light " + std::to_string(base.light) + ", view " + std::to_string(base.view)
                             : shaped ? "a " + shape + " lit and seen from the given directions (Eq. 1)"
                                      : "interpolated directions (Eq. 1)";
    if (json) {
        std::printf("{\"out\": \"%s\", \"format\": \"%s\", \"width\": %u, \"height\": %u", cli::json_escape(out).c_str(),
                    side ? "png-side-by-side" : png ? "png" : "exr", img_w, img_h);
        if (shaped) std::printf(", \"shape\": \"%s\"", shape.c_str());
        if (sampled) std::printf(", \"light\": %u, \"view\": %u", base.light, base.view);
        if (png) std::printf(", \"exposure\": %.6g", exposure);
        if (!ref.empty()) std::printf(", \"snr_db\": %.4f, \"psnr_db\": %.4f, \"rmse\": %.6g", snr, psnr, rmse);
        if (err_scale > 0) std::printf(", \"error_scale\": %.6g", err_scale);
        std::printf("}\n");
    } else if (!quiet) {
        std::printf("%s: %u x %u, %s%s\n", out.c_str(), img_w, img_h, pair.c_str(),
                    side ? " (original | decoded | error)" : "");
        if (!ref.empty())
            std::printf("compared with %s: SNR %.2f dB, PSNR %.2f dB, RMSE %.4g (linear RGB)\n", ref_name.c_str(), snr, psnr, rmse);
        if (err_scale > 0)
            std::printf("error heatmap: black 0, red, yellow, white at |R|+|G|+|B| error %.4g or more (the colour bar)\n", err_scale);
    }
    return 0;
}

}  // namespace btfz::cmd
