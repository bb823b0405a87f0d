// btfz compress: parses the command line into pipeline::CompressParams, runs pipeline::compress
// (pipeline/pipeline.hpp: source -> pre-processing -> engine -> streaming writer) and prints its report.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <limits>

#include <unistd.h>

#include "btfz/json_text.hpp"
#include "btfz/pipeline/compress_pick.hpp"
#include "btfz/pipeline/params.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz compress SRC --out FILE.btfz [options]\n"
    "  SRC                  a Bonn .btf file, an image folder, or synth:PRESET[,size=N][,sampling=S][,seed=S][,scale=X]\n"
    "  --ensemble FILE      dictionaries from an ensemble .btfz (btfz train). Without it, the shipped\n"
    "                       default ensemble for the source's shape when there is one (btfz compress\n"
    "                       prints which; data/ensembles/), else --dicts K random ones. The data are\n"
    "                       pre-processed as the ensemble's training was (e.g. no log). FILE,FILE,...\n"
    "                       with a budget: compress with each, keep the file that decodes best\n"
    "                       (linear-RGB PSNR over 100 random pairs), e.g. a separable and a joint one;\n"
    "                       the entry 'own' is the material's own dictionaries (--joint-rank), e.g.\n"
    "                       --ensemble metal.btfz,own --joint-rank 256,64,64\n"
    "  --no-default-ensemble  random dictionaries even where a default ensemble exists\n"
    "  --stream-encoding layered|plain  coefficient streams as magnitude layers of sorted deltas in\n"
    "                       byte planes (default; a v1.1 file, spec 6.8: about 30% fewer bytes per\n"
    "                       coefficient) or as v1.0 plain streams (for v1.0 readers)\n"
    "                       (also implied by --dicts or --seed); without an ensemble: --dicts K\n"
    "                       random orthonormal dictionaries (an untrained baseline)\n"
    "  --dicts K            dictionaries per channel without --ensemble (default 8)\n"
    "  --seed S             seed of the random dictionaries (default 1)\n"
    "  --joint-rank R[,R,R] without --ensemble: fit one dictionary per channel (K = 1) to this material\n"
    "                       by a truncated HOSVD, one value for all channels or one per channel Y,U,V:\n"
    "                       R > 0 joint angular (spec 6.9: U1, U2 from the patch-mode Grams and an\n"
    "                       (nL nV) x R basis over the light-view pairs, R <= nL*nV), 0 separable (U1..U4\n"
    "                       from the four mode Grams); e.g. 128,0,0. Embedded in the file (a v1.2 file\n"
    "                       when a channel is joint). With --ensemble the ensemble's own kinds are used;\n"
    "                       joint dictionaries run on the native CPU backend (the automatic choice)\n"
    "  --tau Y,U,V          coefficients per patch and channel, one value for all (default 885,64,64,\n"
    "                       capped at the core size: the data-point size, m1*m2*R for joint dictionaries)\n"
    "  --budget-latents N   instead of --tau: a file of at most N fp16 latents per texel, i.e.\n"
    "                       N * 2 * width * height bytes in all (N > 0, may be fractional)\n"
    "  --budget-bytes B     instead of --tau: a file of at most B bytes in all\n"
    "                       A budget counts the whole file, dictionaries included when embedded. Each\n"
    "                       patch and channel is encoded once at --budget-tau-max, then the counts are\n"
    "                       chosen globally (largest weighted s^2 first over all patches and channels)\n"
    "                       and searched with the real, zstd-compressed file size, never above the budget\n"
    "  --budget-space S     the space whose squared error the allocation minimises: log-rgb (default;\n"
    "                       channel weights = squared norms of the YUV -> RGB columns, 3,4.285,1.636, or\n"
    "                       1,1,1 with --no-yuv), normalised (1,1,1), or linear-rgb (per patch and channel:\n"
    "                       the patch mean of std^2 sum_k (rgb_k + log_epsilon)^2 M_kc^2; one more pass)\n"
    "  --budget-weights Y,U,V  explicit squared-error weight per channel instead of --budget-space\n"
    "  --budget-chroma W    U and V weights times W (default 1): more bytes to colour. At 32 latents\n"
    "                       W = 4 lowered u'v' error 10-20% for 0.06-0.3 dB PSNR (README, colour)\n"
    "  --chroma yuv|ratio|auto  working space: yuv (default), ratio = Y, U / (Y + e), V / (Y + e) (spec\n"
    "                       6.11, a v1.3 file; DFMF's chroma: a luminance error keeps the colour; budgets\n"
    "                       then weigh linear RGB), auto = both at the budget, the better decoded file kept\n"
    "  --chroma-offset E    with --chroma ratio: the offset e in the source's linear units (default\n"
    "                       1e-5); below Y ~ e chroma is coded as a difference, not a ratio (README,\n"
    "                       fabric's colour)\n"
    "  --budget-border B    errors on the patches' border texels count (1 + B) times in the allocation\n"
    "                       (default 0), against patch seams (README, seams)\n"
    "  --border-refit B     after the allocation, refit the kept values by least squares with the\n"
    "                       border texels facing another patch weighted 1 + B (default 0; README,\n"
    "                       seams: at 400 x 400, B = 4 took brushed metal's seam score from 0.071\n"
    "                       to 0.044 for 0.26 dB).\n"
    "                       auto: the plain file, then B = 1, 2, 4, 8, 16 (and one midpoint), each\n"
    "                       decoded and its seam score (decoded minus source, btfz compare's) measured;\n"
    "                       of those within --seam-target the best PSNR is kept, else the lowest score\n"
    "  --seam-target T      with --border-refit auto: the seam score to reach (default 0.04; issue 14's\n"
    "                       goal is 0.05)\n"
    "  --seam-pairs N       with --border-refit auto: random pairs measured, seed 1 (default 100)\n"
    "  --value-drop-bits D  values as one-byte codes with D low f16 mantissa bits dropped (spec 6.10,\n"
    "                       LAYQ, a v1.3 file); 0 = exact f16. Default 8 with a budget, layered\n"
    "                       streams and the linear working space (0.6-2 dB better at equal bytes),\n"
    "                       else 0 (in the log space it lost 0.4-0.7 dB)\n"
    "  --zstd-level L       zstd level of the file's chunks, 1..22 (default 19; any level reads the same).\n"
    "                       A budget's search measures at level 6, then a few files at L take the\n"
    "                       bytes L saves (19: 5-8% fewer bytes in the coefficient streams than 6)\n"
    "  --norm-table f32|f16 the per-pair normalisation table: f32 (NORM) or f16 in two byte planes (NRMH,\n"
    "                       spec 6.12, a v1.4 file; a third of the bytes after zstd, the encoder uses the\n"
    "                       rounded statistics). Default f16 with a budget and layered streams, else f32\n"
    "  --budget-tau-max T   candidates per patch and channel (default: 6x the budget's mean count per\n"
    "                       patch and channel, twice that with quantised values, at least 16, at\n"
    "                       most the data-point size and 65535; where that cap keeps an eighth or\n"
    "                       more of a channel's lists whole, the channel's cap doubles and the\n"
    "                       patches are encoded again, at most twice)\n"
    "  --link-ensemble      with --ensemble: the file names the ensemble file (spec section 6.4) instead of\n"
    "                       embedding its dictionaries; readers look for it in the output's folder\n"
    "  --epsilon E          error threshold per element in the normalised space (default 1e-5); not\n"
    "                       normalised, times the mean per-pair variance\n"
    "  --channels Y,U,V     channels to encode (default all)\n"
    "  --patch AxB          patch size in texels (default 10x10)\n"
    "  --batch N            patches per device batch (default: as many as fit 64 MiB)\n"
    "  --no-log --no-yuv --no-normalize   switch pre-processing steps off\n"
    "  --normalize on|off|auto  the per-pair normalisation (off = --no-normalize); auto = both at the\n"
    "                       budget, the better decoded file kept. Default: as the ensemble was trained;\n"
    "                       off for the own dictionaries (--joint-rank, no --ensemble) with --no-log\n"
    "                       and a budget, since the squared error coded is then linear RGB's (brushed\n"
    "                       metal, own joint basis, 32 latents: 45.7 against 37.4 dB, README); else on\n"
    "  --no-early-stop      always keep tau coefficients\n"
    "  --tile AxB           spatial tile of the streams, in patches (default 8x8)\n"
    "  --reference          run the plain C++ reference kernels instead of Vulkan\n"
    "  --device SEL         Vulkan device (index or name substring; default $BTFZ_DEVICE or best)\n"
    "  --json               the report as JSON on stdout\n"
    "  --quiet              no progress line\n"
    "Report: per channel the coefficients kept and the error per element in the normalised space (SNR =\n"
    "mean energy / mean error); with a budget, the error of the decoded file (fp16 values and dictionaries)\n"
    "over the texels inside the image, the file size, bytes and latents per texel, and the size with the\n"
    "dictionaries in a shared ensemble file (counted once for many materials) and embedded.\n";

std::array<uint32_t, 2> pair_flag(const cli::Args& a, const char* name, std::array<uint32_t, 2> dflt, uint32_t max) {
    return a.has(name) ? pipeline::parse_pair(name, a.get(name), max) : dflt;
}

std::string num(double v) { return json::num(v); }

}  // namespace

int compress(const Argv& argv) {
    cli::Args a(argv, {"help", "no-log", "no-yuv", "no-normalize", "no-early-stop", "reference", "quiet", "json",
                       "no-default-ensemble", "link-ensemble"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "ensemble", "dicts", "seed", "tau", "epsilon", "channels", "patch", "batch",
                  "no-log", "no-yuv", "no-normalize", "chroma", "no-early-stop", "tile", "reference", "device", "quiet",
                  "json", "budget-latents", "budget-bytes", "budget-weights", "budget-chroma", "chroma-offset", "budget-border", "border-refit", "seam-target", "seam-pairs", "budget-tau-max", "budget-space",
                  "link-ensemble", "stream-encoding", "no-default-ensemble", "joint-rank", "value-drop-bits", "norm-table",
                  "zstd-level", "normalize"});
    if (a.positional().size() != 1) throw cli::UsageError("expected one source (see --help)");
    const std::string out_path = a.need("out");
    pipeline::CompressParams p;
    p.ensemble = a.get("ensemble");
    p.default_ensemble = !a.has("no-default-ensemble");
    p.link_ensemble = a.has("link-ensemble");
    if (a.has("dicts")) p.dicts = uint32_t(std::clamp<long long>(pipeline::parse_int("dicts", a.get("dicts")), 0, 1 << 30));
    if (a.has("seed")) p.seed = uint64_t(pipeline::parse_int("seed", a.get("seed")));
    if (a.has("joint-rank")) {
        const auto r = pipeline::parse_joint_ranks("joint_rank", a.get("joint-rank"), 3);
        p.joint_rank = std::array<uint32_t, 3>{r[0], r[1], r[2]};
    }
    if (a.has("tau")) {
        const auto t = pipeline::parse_taus("tau", a.get("tau"), 3);
        p.tau = std::array<uint32_t, 3>{t[0], t[1], t[2]};
    }
    if (a.has("budget-latents")) p.budget_latents = pipeline::parse_number("budget_latents", a.get("budget-latents"));
    if (a.has("budget-bytes")) {
        const long long b = pipeline::parse_int("budget_bytes", a.get("budget-bytes"));
        if (b <= 0) throw cli::UsageError("--budget-bytes " + a.get("budget-bytes") + " must be > 0");
        p.budget_bytes = uint64_t(b);
    }
    p.budget_space = a.get("budget-space");
    if (a.has("budget-weights")) {
        const auto w = pipeline::split(a.get("budget-weights"), ',');
        if (w.size() != 3) throw cli::UsageError("--budget-weights '" + a.get("budget-weights") + "': expected Y,U,V");
        p.budget_weights = std::array<double, 3>{};
        for (int i = 0; i < 3; ++i) (*p.budget_weights)[i] = pipeline::parse_number("budget_weights", w[i]);
    }
    if (a.has("budget-chroma")) p.budget_chroma = pipeline::parse_number("budget_chroma", a.get("budget-chroma"));
    if (a.has("budget-border")) p.budget_border = pipeline::parse_number("budget_border", a.get("budget-border"));
    if (a.has("border-refit")) {
        if (a.get("border-refit") == "auto") p.border_refit_auto = true;
        else p.border_refit = pipeline::parse_number("border_refit", a.get("border-refit"));
    }
    if (a.has("seam-target")) p.seam_target = pipeline::parse_number("seam_target", a.get("seam-target"));
    if (a.has("seam-pairs")) {
        const long long n = pipeline::parse_int("seam_pairs", a.get("seam-pairs"));
        if (n < 1) throw cli::UsageError("--seam-pairs " + a.get("seam-pairs") + " must be at least 1");
        p.seam_pairs = uint64_t(n);
    }
    if (a.has("budget-tau-max")) {
        const long long t = pipeline::parse_int("budget_tau_max", a.get("budget-tau-max"));
        if (t < 1 || t > pipeline::kTauMax)
            throw cli::UsageError("--budget-tau-max " + a.get("budget-tau-max") + " must be 1.." + std::to_string(pipeline::kTauMax));
        p.budget_tau_max = uint32_t(t);
    }
    p.epsilon = a.has("epsilon") ? pipeline::parse_number("epsilon", a.get("epsilon")) : p.epsilon;
    p.channels = a.get("channels", "Y,U,V");
    p.patch = pair_flag(a, "patch", p.patch, pipeline::kPatchMax);
    p.tile = pair_flag(a, "tile", p.tile, pipeline::kTileMax);
    if (a.has("batch")) {
        const long long b = pipeline::parse_int("batch", a.get("batch"));
        if (b < 1 || b > 0xffffffffll) throw cli::UsageError("--batch must be >= 1");
        p.batch = uint32_t(b);
    }
    if (a.has("no-log")) p.log = false;
    if (a.has("no-yuv")) p.yuv = false;
    if (a.has("no-normalize")) p.normalize = false;
    const std::string normalize = a.get("normalize", "on");
    if (normalize != "on" && normalize != "off" && normalize != "auto")
        throw cli::UsageError("--normalize '" + normalize + "': expected on, off or auto");
    if (a.has("normalize") && a.has("no-normalize"))
        throw cli::UsageError("--normalize and --no-normalize: give one");
    if (a.has("normalize") && normalize != "auto") p.normalize = normalize == "on";
    const std::string chroma = a.get("chroma", "yuv");
    if (chroma != "yuv" && chroma != "ratio" && chroma != "auto")
        throw cli::UsageError("--chroma '" + chroma + "': expected yuv, ratio or auto");
    if (a.has("chroma") && chroma != "auto") p.ratio_chroma = chroma == "ratio";
    if (a.has("chroma-offset")) p.chroma_offset = pipeline::parse_number("chroma_offset", a.get("chroma-offset"));
    p.early_stop = !a.has("no-early-stop");
    const std::string enc = a.get("stream-encoding", "layered");
    if (enc != "layered" && enc != "plain")
        throw cli::UsageError("--stream-encoding '" + enc + "': expected layered (v1.1) or plain (v1.0)");
    p.stream_encoding = enc == "plain" ? StreamEncoding::Plain : StreamEncoding::Layered;
    if (a.has("value-drop-bits")) {
        const long long d = pipeline::parse_int("value_drop_bits", a.get("value-drop-bits"));
        if (d < 0 || d > 10) throw cli::UsageError("--value-drop-bits " + a.get("value-drop-bits") + ": expected 0..10");
        p.value_drop_bits = uint32_t(d);
    }
    // Its range is CompressParams::validate's check (a ParamError, a usage error like this one's).
    if (a.has("zstd-level"))
        p.zstd_level = int(std::clamp<long long>(pipeline::parse_int("zstd_level", a.get("zstd-level")),
                                                 std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
    if (a.has("norm-table")) {
        const std::string t = a.get("norm-table");
        if (t != "f32" && t != "f16") throw cli::UsageError("--norm-table '" + t + "': expected f32 (NORM) or f16 (NRMH, v1.4)");
        p.norm_table = t == "f16" ? NormTable::F16 : NormTable::F32;
    }
    p.device = a.get("device");
    p.reference = a.has("reference");
    // With several candidates (--ensemble A,B,..., --chroma auto or --normalize auto) compress_pick
    // checks each candidate's parameters before it compresses any.
    if (p.ensemble.find(',') == std::string::npos && chroma != "auto" && normalize != "auto") p.validate();

    const bool quiet = a.has("quiet");
    // A terminal gets one line rewritten in place; a log gets a line per update, at most every 10 s.
    const bool tty = isatty(2);
    double last_line = -1e9;
    pipeline::CompressHooks hooks;
    if (!quiet) {
        hooks.note = [](const std::string& s) { std::fprintf(stderr, "btfz compress: %s\n", s.c_str()); };
        hooks.progress = [&](const engine::CompressProgress& pr) {
            const bool done = pr.patches_done == pr.patch_count;
            if (!tty && !done && pr.seconds - last_line < 10) return;
            last_line = pr.seconds;
            const double rate = pr.patches_done / std::max(pr.seconds, 1e-9);
            std::fprintf(stderr, "%s  %u/%u patches  %.2f patches/s  mean error %.3g  %.0f s left%s", tty ? "\r" : "",
                         pr.patches_done, pr.patch_count, rate, pr.mean_error,
                         (pr.patch_count - pr.patches_done) / std::max(rate, 1e-9), tty ? (done ? "\n" : "   ") : "\n");
        };
    }
    // --ensemble A,B,...: each at the budget, the best decoded file kept (pipeline/compress_pick.hpp).
    pipeline::PickParams pick;
    if (p.ensemble.find(',') != std::string::npos) pick.ensembles = pipeline::split(p.ensemble, ',');
    pick.chroma = chroma == "auto";
    pick.normalize = normalize == "auto";
    const bool picking = !pick.ensembles.empty() || pick.chroma || pick.normalize;
    pipeline::PickReport picked;
    if (picking) {
        picked = pipeline::compress_pick(a.positional()[0], out_path, p, pick, hooks);
        p.ensemble = picked.candidates[picked.picked].ensemble;
    }
    const pipeline::CompressReport r = !picking ? pipeline::compress(a.positional()[0], out_path, p, hooks) : picked.report;
    if (p.link_ensemble && !quiet) {
        const auto od = std::filesystem::absolute(out_path).parent_path();
        const auto ed = std::filesystem::absolute(p.ensemble).parent_path();
        if (std::filesystem::weakly_canonical(od) != std::filesystem::weakly_canonical(ed))
            std::fprintf(stderr, "note: readers look for %s in %s; copy it there\n",
                         std::filesystem::path(p.ensemble).filename().c_str(), od.c_str());
    }
    if (a.has("json")) {
        std::printf("%s", !picking ? r.json().c_str() : picked.json().c_str());
        return 0;
    }
    if (picking) {
        const auto& c = picked.candidates[picked.picked];
        std::printf("picked %s%s%s of %zu candidates (linear-RGB PSNR over %llu random pairs)\n",
                    c.ensemble.empty() ? "the own dictionaries" : c.ensemble.c_str(), c.ratio_chroma ? ", ratio chroma" : ", YUV",
                    c.normalized ? ", normalised per pair" : ", not normalised", picked.candidates.size(),
                    (unsigned long long)pick.pairs);
    }
    const double texels = double(r.width) * r.height;
    std::printf("%s: %u x %u texels, %u patches of %ux%u, %u lights x %u views, K = %u\n", out_path.c_str(), r.width,
                r.height, r.patches, r.m1, r.m2, r.nL, r.nV, r.K);
    if (r.budgeted)
        std::printf("  budget %llu bytes (%.3g latents per texel): file %llu bytes (%.2f%% of the budget), %.3g bytes "
                    "and %.3g latents per texel\n",
                    (unsigned long long)r.budget_bytes, double(r.budget_bytes) / (2.0 * texels),
                    (unsigned long long)r.bytes, 100.0 * double(r.bytes) / double(r.budget_bytes), double(r.bytes) / texels,
                    double(r.bytes) / (2.0 * texels));
    else
        std::printf("  file %llu bytes, %.3g bytes and %.3g latents per texel%s\n", (unsigned long long)r.bytes,
                    double(r.bytes) / texels, double(r.bytes) / (2.0 * texels),
                    r.streamed ? " (tiles streamed to disk as encoded)" : "");
    std::printf("  dictionaries %s: with them in the file %llu bytes, naming a shared ensemble file %llu bytes "
                "(%.3g latents per texel; the ensemble file: %llu bytes, counted once for many materials)\n",
                r.dictionaries_embedded ? "embedded" : "in the shared ensemble file",
                (unsigned long long)r.bytes_with_dictionaries, (unsigned long long)r.bytes_without_dictionaries,
                double(r.bytes_without_dictionaries) / (2.0 * texels), (unsigned long long)r.ensemble_file_bytes);
    if (r.budgeted)
        std::printf("  allocation in %s space: weights Y,U,V %s%s,%s,%s; %llu of %llu candidates (tau_max %u) kept, "
                    "%u files measured, empty file %llu bytes%s%s\n",
                    r.budget_space.c_str(), r.weights_per_patch ? "(mean over patches) " : "", num(r.weights[0]).c_str(),
                    num(r.weights[1]).c_str(), num(r.weights[2]).c_str(), (unsigned long long)r.kept,
                    (unsigned long long)r.candidates, r.tau_max, r.files_measured, (unsigned long long)r.empty_file_bytes,
                    r.pool_exhausted ? "; every candidate fits: raise --budget-tau-max to use the rest" : "",
                    r.lists_at_tau_max ? ("; " + std::to_string(r.lists_at_tau_max) +
                                          " patch channels keep all tau_max (raising --budget-tau-max may help)")
                                             .c_str()
                                       : "");
    if (r.budgeted && r.final_files > 0)
        std::printf("  zstd level %d: %llu coefficients, %llu more than at the search's level %d (%u of the files at level %d)\n",
                    r.zstd_level, (unsigned long long)r.kept, (unsigned long long)(r.kept - r.search_kept),
                    pipeline::kSearchZstdLevel, r.final_files, r.zstd_level);
    if (r.budgeted && r.encodings > 1)
        std::printf("  encoded %u times: the derived cap bound in an eighth of a channel's patches or more, and grew\n",
                    r.encodings);
    for (const auto& c : r.channels) {
        const double per_patch = double(c.coefficients) / r.patches;
        if (r.budgeted)
            std::printf("  %c: %llu coefficients, %.1f per patch (at most %u, of %u candidates), decoded error %.3g per "
                        "element (SNR %.2f dB, working space), %u/%u patches within epsilon, %s errors\n",
                        c.name, (unsigned long long)c.coefficients, per_patch, c.tau, c.cap, c.error, c.snr_db, c.reached,
                        r.patches, c.gram ? "Gram" : "energy");
        else
            std::printf("  %c: tau %u, %.1f coefficients per patch, error %.3g per element (SNR %.2f dB, working "
                        "space), %u/%u patches reached epsilon, %s errors\n",
                        c.name, c.tau, per_patch, c.error, c.snr_db, c.reached, r.patches, c.gram ? "Gram" : "energy");
    }
    if (r.budgeted) std::printf("  all channels: SNR %.2f dB (working space)\n", r.snr_db);
    std::printf("  %.1f s on %s\n", r.seconds, r.device == "cpu-reference" ? "the CPU reference" : r.device.c_str());
    return 0;
}

}  // namespace btfz::cmd
