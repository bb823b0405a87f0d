// btfz compare: quality per byte of a .btfz against its source, beside the PCA baseline at the same
// bytes (issue 8), with the seam score and colour error of issue 14. Definitions: engine/compare.hpp.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "btfz/engine/compare.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/format.hpp"
#include "btfz/io/atomic_file.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/source.hpp"
#include "btfz/reader.hpp"
#include "cli.hpp"
#include "picture.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz compare SRC FILE.btfz [--json] [--pairs all|N] [--seed S] [--baseline pca]\n"
    "             [--baseline-bytes LIST | --baseline-latents LIST] [--pca-transform LIST]\n"
    "             [--heatmap ERR.exr|ERR.png] [--memory-limit MiB] [--cache-mb MiB]\n"
    "             [--threads N] [--quiet]\n"
    "  SRC            the source FILE.btfz was made from: a Bonn .btf, an image folder, a .btfz,\n"
    "                 or synth:PRESET[,size=N][,sampling=S][,seed=S][,scale=X]; same size and directions\n"
    "  --pairs        all (default) sampled light/view pairs, or N distinct random pairs (--seed,\n"
    "                 default 1; all when N is at least their number)\n"
    "  --baseline pca also a per-channel PCA / truncated SVD of SRC (texels x pairs) with fp16 factors\n"
    "                 at the same bytes: three colour transforms (rgb, logY-U/Y-V/Y, yuv-of-logRGB) x\n"
    "                 three rank allocations (weighted, eigenvalue, equal); the best PSNR is reported\n"
    "  --baseline-bytes B1,B2,...  /  --baseline-latents L1,L2,...  the baseline also at these\n"
    "                 budgets (bytes, or fp16 latents per texel = 2 bytes x texels), one analysis\n"
    "  --pca-transform  the baseline's transforms to try, comma-separated (default all three; each\n"
    "                 costs three Gram matrices and eigen-decompositions)\n"
    "  --heatmap      per texel mean |clip(decoded) - clip(source)| over the evaluated pairs and\n"
    "                 R, G, B: .exr with channel 'btfz' (and 'pca' with the baseline), or .png, 8-bit\n"
    "                 grey, white at 10% of the peak or more (btfz left, PCA right with the baseline)\n"
    "  --memory-limit Gram matrices and eigen-solver of the baseline (default 3072 MiB); refused above\n"
    "  --cache-mb     keep the source's images in memory as they are read, up to this (default 1024)\n"
    "  --threads      threads decoding FILE.btfz with the CPU evaluator, and the baseline's\n"
    "                 eigen-decompositions running at once (default: all cores)\n"
    "Figures, over every texel of the evaluated pairs (n = 3 x texels x pairs values of R, G, B):\n"
    "  peak      99.9th percentile of the source values, nearest rank (value at rank ceil(0.999 n))\n"
    "  psnr_rgb  10 log10(peak^2 / MSE), both images clipped to [0, peak]\n"
    "  psnr_log  the same on ln(clip(x) + delta), delta = peak / 1000, with range ln(1001)\n"
    "  mre       mean |clip(D) - clip(S)| / (clip(S) + delta)\n"
    "  snr       per channel R, G, B: 10 log10(sum S^2 / sum (D - S)^2), unclipped\n"
    "  seam_score  (border / interior mean |neighbour difference|) of the decoded image minus the\n"
    "              source's, patch grid of FILE.btfz; 0 = no seams beyond the material's own\n"
    "  colour_error  mean CIE u'v' distance (linear Rec. 709 RGB) where both have luminance\n"
    "              >= peak / 1000, and the worst pair's mean\n"
    "  colour_error_weighted  the same distances weighted by the source's luminance\n"
    "  delta_e00  mean CIEDE2000 between tone-mapped renders (clip(x) / peak, CIELAB, D65 white\n"
    "              = peak), over every texel and pair; delta_e00_chroma without the lightness\n"
    "              term; 1 is about a just-noticeable difference\n"
    "  bytes     size of FILE.btfz (+ its fp16 dictionaries when it names an external ensemble)\n"
    "Exit: 0 done, 1 usage, 2 cannot read a file, 3 invalid .btfz, 4 mismatch or other error.\n";

std::string num(double v) { return json::num(v); }

void figures_text(const char* name, const engine::QualityFigures& f) {
    std::printf("%-8s PSNR %.2f dB (log %.2f dB), MRE %.4f, SNR R/G/B %.2f/%.2f/%.2f dB\n", name, f.psnr_rgb,
                f.psnr_log, f.mre, f.snr[0], f.snr[1], f.snr[2]);
    std::printf("         %llu bytes, %.3f bytes/texel (%.2f fp16 latents), seam score %+.4f (decoded %.4f, source %.4f)\n",
                (unsigned long long)f.bytes, f.bytes_per_texel, f.latents_per_texel, f.seam_score, f.seam_decoded,
                f.seam_source);
    std::printf("         colour error (u'v') mean %.5f, luminance-weighted %.5f, worst pair %.5f (light %u, view %u)\n",
                f.colour_error, f.colour_error_weighted, f.colour_error_worst, f.worst_light, f.worst_view);
    std::printf("         CIEDE2000 of tone-mapped renders mean %.3f, colour part %.3f, worst pair %.3f (light %u, view %u)%s, %.1f s\n",
                f.delta_e00, f.delta_e00_chroma, f.delta_e00_worst, f.de_worst_light, f.de_worst_view,
                f.nonfinite ? (", " + std::to_string(f.nonfinite) + " non-finite decoded values").c_str() : "",
                f.seconds);
}

void write_heatmap(const std::string& path, const engine::CompareResult& r) {
    if (std::filesystem::path(path).extension() == ".exr") {
        io::ExrImage img;
        img.width = r.width;
        img.height = r.height;
        img.channels = {"btfz"};
        img.data = r.heatmap;
        if (r.has_baseline) {
            img.channels.push_back("pca");
            img.data.insert(img.data.end(), r.heatmap_baseline.begin(), r.heatmap_baseline.end());
        }
        img.attributes.push_back({"btfzPeak", num(r.peak)});
        io::write_exr(path, img);
        return;
    }
    // One scale for both maps: white at a mean error of a tenth of the peak.
    const uint32_t gap = r.has_baseline ? 4 : 0, w = r.width * (r.has_baseline ? 2 : 1) + gap;
    std::vector<uint8_t> px(size_t(w) * r.height, 0);
    const double white = 0.1 * r.peak;
    for (int side = 0; side < (r.has_baseline ? 2 : 1); ++side) {
        const std::vector<float>& m = side == 0 ? r.heatmap : r.heatmap_baseline;
        for (uint32_t y = 0; y < r.height; ++y)
            for (uint32_t x = 0; x < r.width; ++x) {
                const double v = std::min(1.0, double(m[size_t(y) * r.width + x]) / white);
                px[size_t(y) * w + side * (r.width + gap) + x] = uint8_t(std::lround(255 * v));
            }
    }
    write_png_grey(path, w, r.height, px);
}

}  // namespace

int compare(const Argv& argv) {
    cli::Args a(argv, {"help", "json", "quiet"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return cli::kOk;
    }
    a.allow_only({"help", "json", "quiet", "pairs", "seed", "baseline", "heatmap", "memory-limit", "cache-mb",
                  "threads", "pca-transform", "baseline-bytes",
                  "baseline-latents"});
    if (a.positional().size() != 2) throw cli::UsageError("expected SRC and FILE.btfz");
    const std::string src_spec = a.positional()[0], path = a.positional()[1];

    engine::CompareParams p;
    const std::string pairs = a.get("pairs", "all");
    if (pairs != "all") {
        const long long n = pipeline::parse_int("pairs", pairs);
        if (n <= 0) throw cli::UsageError("--pairs " + pairs + ": expected 'all' or a positive count");
        p.pairs = uint64_t(n);
    }
    const long long seed = a.get_int("seed", 1);
    if (seed < 0) throw cli::UsageError("--seed must be >= 0");
    p.seed = uint64_t(seed);
    if (a.has("baseline")) {
        if (a.get("baseline") != "pca") throw cli::UsageError("--baseline " + a.get("baseline") + ": only 'pca'");
        p.baseline = true;
    }
    if (a.has("pca-transform")) {
        if (!p.baseline) throw cli::UsageError("--pca-transform needs --baseline pca");
        p.pca.transforms.clear();
        for (const std::string& name : pipeline::split(a.get("pca-transform"), ',')) {
            bool found = false;
            for (auto t : {engine::PcaTransform::LinearRgb, engine::PcaTransform::LogYRatioUV,
                           engine::PcaTransform::YuvOfLogRgb})
                if (name == engine::pca_transform_name(t)) {
                    if (std::find(p.pca.transforms.begin(), p.pca.transforms.end(), t) == p.pca.transforms.end())
                        p.pca.transforms.push_back(t);
                    found = true;
                }
            if (!found)
                throw cli::UsageError("--pca-transform: unknown transform '" + name +
                                      "' (known: rgb, logY-U/Y-V/Y, yuv-of-logRGB)");
        }
        if (p.pca.transforms.empty()) throw cli::UsageError("--pca-transform: no transform given");
    }
    // More budgets for the baseline, from the same analysis (an R-D sweep costs one analysis).
    std::vector<double> sweep_latents;
    for (const char* opt : {"baseline-bytes", "baseline-latents"}) {
        if (!a.has(opt)) continue;
        if (!p.baseline) throw cli::UsageError(std::string("--") + opt + " needs --baseline pca");
        for (const std::string& item : pipeline::split(a.get(opt), ',')) {
            const double v = pipeline::parse_number(opt, item);
            if (!(v > 0) || !std::isfinite(v) || v > 1e15)
                throw cli::UsageError(std::string("--") + opt + " '" + item + "': expected a positive number");
            if (std::string(opt) == "baseline-bytes") p.baseline_sweep.push_back(uint64_t(v));
            else sweep_latents.push_back(v);  // bytes once the texel count is known
        }
    }
    const long long mem = a.get_int("memory-limit", 3072), cache = a.get_int("cache-mb", 1024);
    if (mem <= 0 || mem > (1ll << 24)) throw cli::UsageError("--memory-limit: expected 1 to 16777216 MiB");
    if (cache < 0 || cache > (1ll << 24)) throw cli::UsageError("--cache-mb: expected 0 to 16777216 MiB");
    p.pca.limits.memory_limit_bytes = uint64_t(mem) << 20;
    p.cache_limit_bytes = uint64_t(cache) << 20;
    const long long threads = a.get_int("threads", 0);
    if (threads < 0 || threads > 256) throw cli::UsageError("--threads: expected 1 to 256 (0: all cores)");
    p.threads = uint32_t(threads);
    p.pca.limits.threads = uint32_t(threads);
    const std::string heatmap = a.get("heatmap");
    if (a.has("heatmap")) {
        const std::filesystem::path hp(heatmap);
        if (hp.extension() != ".exr" && hp.extension() != ".png")
            throw cli::UsageError("--heatmap " + heatmap + ": expected a .exr or .png file");
        p.heatmap = true;
    }
    const bool json = a.has("json"), quiet = a.has("quiet") || json;
    if (!quiet) p.log = [](const std::string& s) { std::fprintf(stderr, "compare: %s\n", s.c_str()); };

    pipeline::CompareParams cp;
    cp.engine = p;
    cp.baseline_latents = sweep_latents;
    const pipeline::CompareReport rep = pipeline::compare(src_spec, path, cp, p.log);
    const engine::CompareResult& r = rep.result;
    if (p.heatmap) write_heatmap(heatmap, r);
    if (json) {
        std::fputs(rep.json().c_str(), stdout);
        return cli::kOk;
    }
    std::printf("%s against %s: %u x %u texels, %zu of %u x %u pairs, peak %.5g\n", path.c_str(),
                rep.source.c_str(), r.width, r.height, r.pairs.size(), r.nL, r.nV, r.peak);
    figures_text("btfz", r.btfz);
    if (r.has_baseline) {
        const auto& b = r.baseline_model;
        std::printf("PCA at the same bytes: %s, %s allocation, ranks %u/%u/%u (%.1f s in all)\n",
                    engine::pca_transform_name(b.transform), engine::pca_allocation_name(b.allocation), b.ranks[0],
                    b.ranks[1], b.ranks[2], r.pca_seconds);
        figures_text("pca", r.baseline);
        for (const auto& sp : r.sweep)
            std::printf("pca at %llu bytes (%.2f latents/texel): %s, %s, ranks %u/%u/%u: PSNR %.2f dB (log %.2f dB), "
                        "seam %+.4f, u'v' %.5f, dE00 %.3f\n",
                        (unsigned long long)sp.budget, double(sp.budget) / (2.0 * r.width * r.height),
                        engine::pca_transform_name(sp.model.transform), engine::pca_allocation_name(sp.model.allocation),
                        sp.model.ranks[0], sp.model.ranks[1], sp.model.ranks[2], sp.figures.psnr_rgb,
                        sp.figures.psnr_log, sp.figures.seam_score, sp.figures.colour_error,
                        sp.figures.delta_e00);
    }
    if (p.heatmap) std::printf("heatmap: %s\n", heatmap.c_str());
    return cli::kOk;
}

}  // namespace btfz::cmd
