// btfz render: decode a .btfz image on the device (sampled or arbitrary directions, Eq. 1, or a lit
// shape) to EXR or PNG, optionally beside its source, rendered by the same renderer (the source
// evaluated with the same interpolation), with an error map and SNR/PSNR.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>

#include "btfz/evaluate.hpp"
#include "btfz/pipeline/render.hpp"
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
    "             [--crop X,Y,W,H] [--cpu] [--device SEL] [--json] [--quiet]\n"
    "  --light/--view        sampled direction indices into the file's tables\n"
    "  --light-dir/--view-dir  any directions, theta,phi in degrees (Eq. 1 angular interpolation)\n"
    "  --out X.png (or --png) a tone-mapped 8-bit sRGB PNG: linear RGB times the exposure, clipped\n"
    "                        to 1; default exposure maps the 99.5th percentile to 1. Else a float EXR.\n"
    "  --compare SRC         also render the source the same way (at the sampled pair, or at any\n"
    "                        directions and on a shape with the same interpolation, spec 8.3, on the\n"
    "                        source's own direction tables; at most 1 GiB of its images held): prints\n"
    "                        SNR, PSNR (peak = the source's largest value) and RMSE over the pixels\n"
    "                        that show the surface; checked before anything is written. --error-map\n"
    "                        writes |decoded - source| (EXR, or a PNG heatmap)\n"
    "  --side-by-side        --out PNG = original | decoded | error heatmap (black, red, yellow, white\n"
    "                        at the printed error scale) with its colour bar\n"
    "  --shape plane|sphere|cylinder [--size 256x256]  an orthographic camera along -view-dir at a\n"
    "                        unit shape lit from --light-dir (world frame, z up); each pixel evaluates\n"
    "                        the BTF (Eq. 1) at its texture coordinates in its local frame; no cosine\n"
    "                        is added; pixels that miss or face away from the light or camera are black\n"
    "  --crop X,Y,W,H        only the W x H pixels from (X, Y) (texels, or pixels of a shape's\n"
    "                        picture) are written and measured: a detail of a large material\n"
    "  --cpu                 decode with the CPU evaluator instead of the GPU\n"
    "  --json                only a JSON object on stdout (out, size, pair, snr_db, psnr_db, rmse)\n";

Direction parse_dir(const std::string& flag, const std::string& v) {
    double t, p;
    char extra;
    if (std::sscanf(v.c_str(), "%lf,%lf%c", &t, &p, &extra) != 2 || !(t >= 0 && t <= 90))
        throw cli::UsageError("--" + flag + " '" + v + "': expected THETA,PHI in degrees, 0 <= theta <= 90");
    return Direction{float(t * M_PI / 180), float(p * M_PI / 180)};
}
}  // namespace

int render(const Argv& argv) {
    cli::Args a(argv, {"help", "cpu", "json", "quiet", "png", "side-by-side"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "light", "view", "light-dir", "view-dir", "compare", "error-map", "cpu", "device",
                  "json", "quiet", "png", "side-by-side", "exposure", "shape", "size", "crop"});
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
    const std::string shape = a.get("shape");
    if (a.has("shape") && shape != "plane" && shape != "sphere" && shape != "cylinder")
        throw cli::UsageError("--shape '" + shape + "': plane, sphere or cylinder");
    if (a.has("shape") && sampled) throw cli::UsageError("--shape takes --light-dir and --view-dir (world frame, z up)");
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
    if (!Evaluator(m).has_rgb()) {
        std::string names;
        for (const auto& c : m.channels) names += std::string(" ") + c.name;
        throw cli::InputError(file + " has channels" + names + " only; RGB needs all three (use btfz export --channel)");
    }
    pipeline::RenderParams rp;
    rp.sampled = sampled;
    if (sampled) {
        const long long l = a.get_int("light", -1), v = a.get_int("view", -1);
        if (l < 0 || l >= (long long)m.lights.size())
            throw cli::UsageError("--light " + a.get("light") + " outside 0.." + std::to_string(m.lights.size() - 1));
        if (v < 0 || v >= (long long)m.views.size())
            throw cli::UsageError("--view " + a.get("view") + " outside 0.." + std::to_string(m.views.size() - 1));
        rp.light = uint32_t(l);
        rp.view = uint32_t(v);
    } else {
        rp.light_dir = parse_dir("light-dir", a.need("light-dir"));
        rp.view_dir = parse_dir("view-dir", a.need("view-dir"));
    }
    rp.shape = shape;
    rp.width = out_w;
    rp.height = out_h;
    rp.cpu = a.has("cpu");
    rp.device = a.get("device");
    rp.validate();
    const bool shaped = a.has("shape");
    uint32_t img_w = shaped ? out_w : m.width, img_h = shaped ? out_h : m.height;
    std::array<uint32_t, 4> window{0, 0, img_w, img_h};
    if (a.has("crop")) {
        unsigned long long q[4];
        char extra;
        if (std::sscanf(a.get("crop").c_str(), "%llu,%llu,%llu,%llu%c", &q[0], &q[1], &q[2], &q[3], &extra) != 4 ||
            a.get("crop").find('-') != std::string::npos || *std::max_element(q, q + 4) > 8192)
            throw cli::UsageError("--crop '" + a.get("crop") + "': expected X,Y,W,H in pixels, each 0..8192");
        for (int i = 0; i < 4; ++i) window[i] = uint32_t(q[i]);
        pipeline::check_crop(img_w, img_h, window[0], window[1], window[2], window[3]);
        img_w = window[2];
        img_h = window[3];
    }
    const bool cropped = a.has("crop");
    const uint64_t texels = uint64_t(img_w) * img_h;
    std::vector<float> ref;  // planar R, G, B of the source, rendered as the material is
    std::string ref_name;
    uint64_t ref_pairs = 0;
    if (a.has("compare")) {
        if (const std::string why = cli::unreadable_source(compare); !why.empty()) throw IoError(why);
        auto src = io::open_source(compare);
        if (src->width() != m.width || src->height() != m.height || src->lights().size() != m.lights.size() ||
            src->views().size() != m.views.size())
            throw cli::InputError(compare + ": " + std::to_string(src->width()) + "x" + std::to_string(src->height()) + " texels, " +
                                  std::to_string(src->lights().size()) + " x " + std::to_string(src->views().size()) +
                                  " directions; " + file + " has " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                                  ", " + std::to_string(m.lights.size()) + " x " + std::to_string(m.views.size()));
        // The same renderer on the source: the sampled image, or each pixel's directions
        // interpolated over the source's own tables (too many images to hold: refused here).
        pipeline::RenderResult sr = pipeline::render_source(*src, m.pre, rp);
        if (cropped) sr = pipeline::crop(sr, window[0], window[1], window[2], window[3]);
        ref = std::move(sr.rgb);
        ref_pairs = sr.source_pairs;
        ref_name = src->describe();
    }
    io::ExrImage img;
    img.width = img_w;
    img.height = img_h;
    img.channels = {"R", "G", "B"};
    pipeline::RenderResult rr = pipeline::render(m, rp);
    if (cropped) rr = pipeline::crop(rr, window[0], window[1], window[2], window[3]);
    img.data = std::move(rr.rgb);
    float err_scale = 0;
    const pipeline::ImageFigures fig = ref.empty() ? pipeline::ImageFigures{} : pipeline::image_figures(img.data, ref, &rr.covered);
    const double snr = fig.snr_db, psnr = fig.psnr_db, rmse = fig.rmse;
    // The original sets the exposure of every panel so they compare like for like.
    const float exposure = a.has("exposure") ? float(exposure_opt)
                                             : auto_exposure(ref.empty() ? img.data.data() : ref.data(), texels);
    if (side) {
        // original | decoded | |decoded - original| heatmap with its colour bar; each panel scaled up
        // to at least 256 pixels high so small materials can be seen.
        const uint32_t k = std::max<uint32_t>(1, std::min<uint32_t>(16, (256 + img_h - 1) / img_h));
        const Picture orig = upscale(tone_map(ref.data(), img_w, img_h, exposure), k);
        const Picture dec = upscale(tone_map(img.data.data(), img_w, img_h, exposure), k);
        const Picture heat = upscale(error_heatmap(img.data.data(), ref.data(), img_w, img_h, err_scale), k);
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
            write_png(error_map, error_heatmap(img.data.data(), ref.data(), img_w, img_h, s));
            err_scale = s;
        } else {
            io::write_exr(error_map, e);
        }
    }
    const std::string pair = sampled ? "light " + std::to_string(rp.light) + ", view " + std::to_string(rp.view)
                             : shaped ? "a " + shape + " lit and seen from the given directions (Eq. 1)"
                                      : "interpolated directions (Eq. 1)";
    if (json) {
        std::printf("{\"out\": \"%s\", \"format\": \"%s\", \"width\": %u, \"height\": %u", cli::json_escape(out).c_str(),
                    side ? "png-side-by-side" : png ? "png" : "exr", img_w, img_h);
        if (shaped) std::printf(", \"shape\": \"%s\"", shape.c_str());
        if (cropped) std::printf(", \"crop\": [%u, %u, %u, %u]", window[0], window[1], window[2], window[3]);
        if (sampled) std::printf(", \"light\": %u, \"view\": %u", rp.light, rp.view);
        if (png) std::printf(", \"exposure\": %.6g", exposure);
        if (!ref.empty())
            std::printf(", \"snr_db\": %.4f, \"psnr_db\": %.4f, \"rmse\": %.6g, \"source_pairs\": %llu", snr, psnr, rmse,
                        (unsigned long long)ref_pairs);
        if (err_scale > 0) std::printf(", \"error_scale\": %.6g", err_scale);
        std::printf("}\n");
    } else if (!quiet) {
        const std::string where = cropped ? " from (" + std::to_string(window[0]) + ", " + std::to_string(window[1]) + ")" : "";
        std::printf("%s: %u x %u%s, %s%s\n", out.c_str(), img_w, img_h, where.c_str(), pair.c_str(),
                    side ? " (original | decoded | error)" : "");
        if (!ref.empty())
            std::printf("compared with %s (rendered the same way, %llu of its light/view images): SNR %.2f dB, PSNR %.2f dB, "
                        "RMSE %.4g (linear RGB)\n",
                        ref_name.c_str(), (unsigned long long)ref_pairs, snr, psnr, rmse);
        if (err_scale > 0)
            std::printf("error heatmap: black 0, red, yellow, white at |R|+|G|+|B| error %.4g or more (the colour bar)\n", err_scale);
    }
    return 0;
}

}  // namespace btfz::cmd
