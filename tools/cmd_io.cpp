// btfz export | import-sparsebtf: BTF data in and out (io/).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "btfz/colour.hpp"
#include "btfz/format.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/image_folder.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/io/sparsebtf_import.hpp"
#include "btfz/pipeline/export.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "picture.hpp"

namespace btfz::cmd {
namespace {

const char* kSourceHelp =
    "SRC is a Bonn .btf file, an image folder (btfz-images.json + EXR per pair), a .btfz material, or\n"
    "synth:PRESET[,size=64|64x48][,sampling=ubo2014|small|rings:N][,seed=S][,scale=X] with PRESET one of\n"
    "leather, fabric, brushed_metal, stone ('small' = 25 directions, the default; scale: the pattern X\n"
    "times the preset's size, 0.25..16, e.g. 1.17 for a weave whose period is no whole number of texels).\n";

}  // namespace

int export_image(const Argv& argv) {
    cli::Args a(argv, {"help", "all", "contact-sheet", "quiet", "json"});
    a.allow_only({"help", "light", "view", "channel", "space", "out", "all", "contact-sheet", "grid", "thumb", "exposure",
                  "quiet", "json"});
    if (a.has("help")) {
        std::printf("btfz export SRC --light L --view V [--channel rgb|Y|U|V] [--space linear|log|normalized]\n"
                    "            --out FILE.exr|FILE.png [--exposure E] [--json] [--quiet]\n"
                    "btfz export SRC --all --out DIR              every pair as an image folder (btfz-images.json + EXR)\n"
                    "btfz export SRC --contact-sheet --out SHEET.png [--grid N] [--thumb PIXELS]\n"
                    "Writes the image of sampled light L and view V (indices into the direction tables) as a float\n"
                    "EXR, pixel (x, y) = texel (x, y). rgb gives channels R, G, B; Y, U or V one channel 'Y'.\n"
                    "Spaces: linear reflectance, log (log(c + 1e-5)), normalized (per-pair (c - mean) / std;\n"
                    "for a plain source the statistics take one pass over it). Default space: linear for rgb,\n"
                    "log for Y, U, V. A .btfz is decoded; one holding only some of Y, U, V exports those\n"
                    "channels in log or normalized space, and refuses rgb (exit 3).\n"
                    "--out FILE.png: tone-mapped 8-bit sRGB of linear rgb (exposure: 99.5th percentile to 1).\n"
                    "--all: DIR must not exist; it appears complete or not at all; any SRC can be read back from it.\n"
                    "--contact-sheet: a grid of N x N pairs (default 8; rows lights, columns views, spread evenly\n"
                    "over the tables), each image shrunk to about --thumb pixels (default 96), one exposure.\n%s",
                    kSourceHelp);
        return 0;
    }
    if (a.positional().size() != 1) throw cli::UsageError("expected one SRC");
    const std::string spec = a.positional()[0], out = a.need("out");
    const bool all = a.has("all"), sheet = a.has("contact-sheet"), json = a.has("json"), quiet = a.has("quiet") || json;
    if (all && sheet) throw cli::UsageError("give --all or --contact-sheet, not both");
    if ((all || sheet) && (a.has("light") || a.has("view") || a.has("channel") || a.has("space")))
        throw cli::UsageError(std::string(all ? "--all" : "--contact-sheet") +
                              " takes every pair in linear RGB: no --light, --view, --channel or --space");
    if (!sheet && (a.has("grid") || a.has("thumb"))) throw cli::UsageError("--grid and --thumb go with --contact-sheet");
    cli::check_out(out, {spec});
    const bool png = cli::is_stdin(out) ? false : is_png_path(out);
    if (sheet && !png) throw cli::UsageError("--contact-sheet writes a PNG: --out SHEET.png");
    if (all && png) throw cli::UsageError("--all writes a folder of EXR images: --out DIR");
    const double exposure = a.get_double("exposure", 0);
    if (a.has("exposure") && (!(exposure > 0 && std::isfinite(exposure)) || !png || sheet))
        throw cli::UsageError("--exposure E > 0 applies to one image written as PNG");
    const long long grid = a.get_int("grid", 8), thumb = a.get_int("thumb", 96);
    if (grid < 1 || grid > 64) throw cli::UsageError("--grid must be 1..64");
    if (thumb < 8 || thumb > 1024) throw cli::UsageError("--thumb must be 8..1024");

    if (all || sheet) {
        if (all) {
            std::error_code ec;
            if (std::filesystem::exists(out, ec)) throw IoError(out + ": already exists; --all writes a new folder (not overwriting)");
        }
        if (const std::string why = cli::unreadable_source(spec); !why.empty()) throw IoError(why);
        const auto src = io::open_source(spec);
        if (!src->has_rgb()) {
            const auto* b = dynamic_cast<const io::BtfzSource*>(src.get());
            throw cli::InputError(src->describe() + ": holds only channel(s) " + (b ? b->channel_list() : std::string("?")) +
                                  "; --all and --contact-sheet need all of Y, U and V (use --channel for one image)");
        }
        const size_t pairs = src->lights().size() * src->views().size();
        if (all) {
            if (!quiet)  // float RGB before the EXR's own compression: a full UBO2014 material is ~44 GB
                std::fprintf(stderr, "btfz export: writing %zu images of %ux%u to %s (up to %.1f MB of float RGB)\n", pairs,
                             src->width(), src->height(), out.c_str(), double(pairs) * src->width() * src->height() * 12 / 1e6);
            io::write_image_folder(*src, out);
            if (json)
                std::printf("{\"out\": \"%s\", \"format\": \"btfz-images\", \"width\": %u, \"height\": %u, \"lights\": %zu, "
                            "\"views\": %zu, \"images\": %zu}\n",
                            cli::json_escape(out).c_str(), src->width(), src->height(), src->lights().size(), src->views().size(), pairs);
            else if (!quiet)
                std::printf("wrote %s: %zu images (%zu lights x %zu views) of %ux%u and %s\n", out.c_str(), pairs,
                            src->lights().size(), src->views().size(), src->width(), src->height(), io::kImageIndexName);
        } else {
            std::vector<uint32_t> ls, vs;
            const Picture p = contact_sheet(*src, uint32_t(grid), uint32_t(thumb), ls, vs);
            write_png(out, p);
            auto list = [](const std::vector<uint32_t>& x) {
                std::string s;
                for (size_t i = 0; i < x.size(); ++i) s += (i ? ", " : "") + std::to_string(x[i]);
                return s;
            };
            if (json)
                std::printf("{\"out\": \"%s\", \"format\": \"png-contact-sheet\", \"width\": %u, \"height\": %u, \"lights\": [%s], "
                            "\"views\": [%s]}\n",
                            cli::json_escape(out).c_str(), p.width, p.height, list(ls).c_str(), list(vs).c_str());
            else if (!quiet)
                std::printf("wrote %s: %ux%u pixels, rows lights %s, columns views %s\n", out.c_str(), p.width, p.height,
                            list(ls).c_str(), list(vs).c_str());
        }
        return cli::kOk;
    }

    const std::string channel = a.get("channel", "rgb");
    if (channel != "rgb" && channel != "Y" && channel != "U" && channel != "V")
        throw cli::UsageError("--channel '" + channel + "' is not rgb, Y, U or V");
    const std::string space = a.get("space", channel == "rgb" ? "linear" : "log");
    if (space != "linear" && space != "log" && space != "normalized")
        throw cli::UsageError("--space '" + space + "' is not linear, log or normalized");
    if (png && (channel != "rgb" || space != "linear"))
        throw cli::UsageError("--out " + out + ": a PNG shows linear rgb; --channel " + channel + " --space " + space +
                              " values need an EXR");
    const long long L = cli::Args::parse_int("light", a.need("light")), V = cli::Args::parse_int("view", a.need("view"));

    if (const std::string why = cli::unreadable_source(spec); !why.empty()) throw IoError(why);
    const auto src = io::open_source(spec);
    const size_t nL = src->lights().size(), nV = src->views().size();
    if (L < 0 || size_t(L) >= nL)
        throw cli::UsageError("--light " + std::to_string(L) + " is outside 0.." + std::to_string(nL - 1) + " of " + spec);
    if (V < 0 || size_t(V) >= nV)
        throw cli::UsageError("--view " + std::to_string(V) + " is outside 0.." + std::to_string(nV - 1) + " of " + spec);

    const auto note = [](const std::string& s) { std::fprintf(stderr, "btfz export: %s\n", s.c_str()); };
    pipeline::Image pic = pipeline::export_pair(*src, uint32_t(L), uint32_t(V), channel, space, note);
    io::ExrImage img;
    img.width = pic.width;
    img.height = pic.height;
    img.channels = channel == "rgb" ? std::vector<std::string>{"R", "G", "B"} : std::vector<std::string>{"Y"};
    img.data = std::move(pic.data);
    float used_exposure = 0;
    if (png) {
        used_exposure = a.has("exposure") ? float(exposure) : auto_exposure(img.data.data(), uint64_t(img.width) * img.height);
        write_png(out, tone_map(img.data.data(), img.width, img.height, used_exposure));
    } else {
        img.attributes = {{"btfzSource", spec}, {"btfzChannel", channel}, {"btfzSpace", space},
                          {"btfzLight", std::to_string(L)}, {"btfzView", std::to_string(V)}};
        io::write_exr(out, img);
    }
    if (json)
        std::printf("{\"out\": \"%s\", \"format\": \"%s\", \"width\": %u, \"height\": %u, \"light\": %lld, \"view\": %lld, "
                    "\"channel\": \"%s\", \"space\": \"%s\"%s}\n",
                    cli::json_escape(out).c_str(), png ? "png" : "exr", img.width, img.height, L, V, channel.c_str(), space.c_str(),
                    png ? (", \"exposure\": " + std::to_string(used_exposure)).c_str() : "");
    else if (!quiet)
        std::printf("wrote %s: %ux%u, light %lld, view %lld, channel %s, %s space\n", out.c_str(), img.width, img.height,
                    L, V, channel.c_str(), space.c_str());
    return cli::kOk;
}

int import_sparsebtf(const Argv& argv) {
    cli::Args a(argv, {"help", "quiet", "json"});
    a.allow_only({"help", "dictionaries", "coefficients", "material", "angles", "out", "ensemble-out", "quiet", "json"});
    if (a.has("help")) {
        std::printf("btfz import-sparsebtf --dictionaries DIR --coefficients DIR --material NAME --angles FILE\n"
                    "                      --out FILE.btfz [--json] [--quiet]\n"
                    "btfz import-sparsebtf --dictionaries DIR --ensemble-out ENSEMBLE.btfz [--json] [--quiet]\n"
                    "Converts the SparseBTF reference release (DictEnsOrth4D{Y,U,V}.bin, Coeffs_BTF_NAME_EPS_{Y,U,V}.bin,\n"
                    "NAME_mean_std.bin, bonn_angles.bin) into a .btfz material with exactly the published\n"
                    "coefficients and memberships. Channels without a coefficient file are absent from the output.\n"
                    "--ensemble-out: the published dictionaries alone as an ensemble file (taus 885,64,64, epsilon\n"
                    "1e-5, pre-processing log + YUV + per-angle normalisation recorded), for btfz compress --ensemble\n"
                    "on UBO2014 sources (10x10x151x151 data points).\n");
        return 0;
    }
    if (!a.positional().empty()) throw cli::UsageError("import-sparsebtf takes no positional arguments");
    if (a.has("ensemble-out")) {
        for (const char* f : {"coefficients", "material", "angles", "out"})
            if (a.has(f)) throw cli::UsageError(std::string("--ensemble-out writes the dictionaries alone; --") + f + " does not apply");
        const std::string out = a.get("ensemble-out");
        cli::check_out(out, {}, "--ensemble-out");
        const EnsembleSet e = io::import_sparsebtf_dictionaries(a.need("dictionaries"));
        write_ensemble(out, e);
        std::string chans;
        for (const auto& c : e.channels) chans += c.name;
        if (a.has("json"))
            std::printf("{\"ensemble_out\": \"%s\", \"channels\": \"%s\", \"K\": %u, \"bytes\": %llu}\n",
                        cli::json_escape(out).c_str(), chans.c_str(), e.channels[0].ensemble.K,
                        (unsigned long long)std::filesystem::file_size(out));
        else if (!a.has("quiet"))
            std::printf("wrote %s: ensemble of channels %s, K = %u, shape %ux%ux%ux%u\n", out.c_str(), chans.c_str(),
                        e.channels[0].ensemble.K, e.channels[0].ensemble.shape.m1, e.channels[0].ensemble.shape.m2,
                        e.channels[0].ensemble.shape.nL, e.channels[0].ensemble.shape.nV);
        return cli::kOk;
    }
    const std::string out = a.need("out");
    cli::check_out(out, {a.get("angles")});
    const bool json = a.has("json"), quiet = a.has("quiet") || json;
    const io::SparseBtfImport r = io::import_sparsebtf_release(a.need("dictionaries"), a.need("coefficients"),
                                                               a.need("material"), a.need("angles"));
    if (!quiet)
        for (const auto& n : r.notes) std::printf("%s\n", n.c_str());
    write_material(out, r.material);
    std::string chans, absent;
    for (const auto& c : r.material.channels) chans += c.name;
    for (char c : r.absent) absent += c;
    if (json) {
        std::printf("{\"out\": \"%s\", \"width\": %u, \"height\": %u, \"lights\": %zu, \"views\": %zu, \"channels\": \"%s\", "
                    "\"absent\": \"%s\", \"notes\": [",
                    cli::json_escape(out).c_str(), r.material.width, r.material.height, r.material.lights.size(),
                    r.material.views.size(), chans.c_str(), absent.c_str());
        for (size_t i = 0; i < r.notes.size(); ++i) std::printf("%s\"%s\"", i ? ", " : "", cli::json_escape(r.notes[i]).c_str());
        std::printf("]}\n");
    } else if (!quiet) {
        std::printf("wrote %s: %ux%u texels, %zu x %zu directions, channels %s", out.c_str(), r.material.width,
                    r.material.height, r.material.lights.size(), r.material.views.size(), chans.c_str());
        if (!absent.empty()) std::printf(" (absent: %s; this material has no RGB)", absent.c_str());
        std::printf("\n");
    }
    return cli::kOk;
}

}  // namespace btfz::cmd
