// btfz bench ceiling: the representation ceiling of issue 13 (engine/ceiling.hpp): a single
// dictionary fitted to the material itself (its own HOSVD, separable 4D or with one joint (l, v)
// angular mode), coefficients kept globally, in btfz's log working space and in the linear one,
// beside the PCA baseline of `btfz compare --baseline pca` at the same bytes.
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/engine/ceiling.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/format.hpp"
#include "btfz/io/source.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/params.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz bench ceiling SRC [--latents 8,16,32,64] [--patch 10x10] [--overlap O | --border-refit B] [--weighting coefficient|channel|none]\n"
    "                       [--coefficient-bytes B] [--value-drop-bits D] [--no-pca] [--json]\n"
    "The fitted single-dictionary bound (issue 13): per channel the material's own HOSVD (K = 1, an\n"
    "orthonormal basis per mode fitted to all its patches), coefficients kept globally by the largest\n"
    "sqrt(w) |s| over all patches and channels (w: the channel's mean linear-RGB sensitivity, or each\n"
    "coefficient's linearised linear-RGB energy with --weighting coefficient),\n"
    "values rounded to fp16, decoded and measured in linear RGB exactly as `btfz compare` measures\n"
    "(peak = 99.9th percentile of the source, both clipped to [0, peak]). Budgets of 2 x texels x L\n"
    "bytes; the spec's storage formula with K = 1 (section 6.7): 3 bytes per patch and channel\n"
    "(membership, count) and 5 per coefficient; dictionaries not counted, reported separately.\n"
    "  representations  A: separable U1, U2, UL, UV;  B: U1, U2 and one joint basis over the nL nV pairs\n"
    "  working spaces   log (btfz's log, YUV, per-pair normalisation) and linear (YUV, normalisation;\n"
    "                   --no-normalize: neither normalised)\n"
    "  PCA              compare's baseline at the same bytes (best transform x allocation)\n"
    "  --latents L,..   fp16 latents per texel (default 8,16,32,64)\n"
    "  --patch AxB      patch size (default 10x10)\n"
    "  --overlap O      overlapping patches (issue 14): origins every A - O (B - O) texels, a texel blends\n"
    "                   the patches that cover it with a linear window over the O shared texels (a\n"
    "                   partition of unity); the seam score then looks at every patch edge. 2 O <= A, B\n"
    "  --border-refit B the kept values refitted by least squares with the border texels that face\n"
    "                   another patch weighted 1 + B (issue 14's border-aware values, as `btfz compress\n"
    "                   --border-refit`); not with --overlap\n"
    "  --coefficient-bytes B  the price of a coefficient (default 5, the storage formula); to compare\n"
    "                   codings at equal bytes, what a file's coded streams store per coefficient\n"
    "                   (btfz info: stored bytes of the value and location streams / coefficients)\n"
    "  --value-drop-bits D  the kept values as a LAYQ reader decodes them (spec 6.10; 0 = exact f16)\n"
    "  --chroma-weight W  the U and V weights of the channel weighting times W (default 1), as `btfz\n"
    "                   compress --budget-chroma W`\n"
    "  --weighting W    channel (default): w = the channel's mean |d rgb / d c|^2; coefficient: w = the\n"
    "                   sum over the patch's samples of |d rgb / d c|^2 times the basis function squared;\n"
    "                   none: w = 1 (|s| in the normalised working space)\n"
    "  --no-pca         skip the PCA baseline\n"
    "  --no-dictionaries  skip the second table (all bytes counted: each basis truncated to the columns\n"
    "                   the kept coefficients use, fp16, counted in the budget)\n"
    "  --cache-mb N     keep the source's images in memory up to N MiB (default 1024)\n"
    "  --space S        log, linear or both (default) working spaces\n"
    "  --epsilon E      the offset e of the log and of ratio chroma (default 1e-5)\n"
    "  --ratio-chroma   both working spaces with ratio chroma: f(Y), U / (Y + e), V / (Y + e) of linear\n"
    "                   RGB's YUV (f = ln(Y + e) in the log space), e = 1e-5, in place of YUV\n"
    "  --no-normalize   both working spaces without the per-pair normalisation (spec 6.2): the linear\n"
    "                   space's squared error is then linear RGB's, as in `btfz compress` with the\n"
    "                   material's own dictionaries (README, \"The per-pair normalisation, off\")\n";

}  // namespace

int bench_ceiling(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-pca", "no-dictionaries", "ratio-chroma", "no-normalize"});
    a.allow_only({"json", "help", "weighting", "no-pca", "no-dictionaries", "latents", "patch", "cache-mb", "ratio-chroma", "no-normalize", "space", "epsilon", "overlap", "border-refit", "coefficient-bytes", "value-drop-bits", "chroma-weight"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    if (a.positional().size() != 1) throw cli::UsageError("expected one source SRC (see --help)");
    engine::CeilingParams p;
    if (a.has("latents")) {
        p.latents.clear();
        for (const std::string& s : pipeline::split(a.get("latents"), ',')) {
            const long long v = cli::Args::parse_int("latents", s);
            if (v < 1 || v > 100000) throw cli::UsageError("--latents: " + s + " is not 1..100000");
            p.latents.push_back(uint32_t(v));
        }
        if (p.latents.empty()) throw cli::UsageError("--latents: no budget given");
    }
    if (a.has("patch")) {
        const std::string s = a.get("patch");
        const size_t x = s.find('x');
        if (x == std::string::npos) throw cli::UsageError("--patch " + s + ": expected AxB, e.g. 10x10");
        const long long m1 = cli::Args::parse_int("patch", s.substr(0, x)),
                        m2 = cli::Args::parse_int("patch", s.substr(x + 1));
        if (m1 < 1 || m2 < 1 || m1 > 64 || m2 > 64) throw cli::UsageError("--patch " + s + ": sides must be 1..64");
        p.m1 = uint32_t(m1);
        p.m2 = uint32_t(m2);
    }
    const long long overlap = a.get_int("overlap", 0);
    if (overlap < 0 || overlap > 32) throw cli::UsageError("--overlap must be 0..32 texels");
    p.overlap = uint32_t(overlap);
    if (a.has("border-refit")) p.border_refit = pipeline::parse_number("border_refit", a.get("border-refit"));
    // Its range is engine::ceiling's check (an invalid_argument, a usage error below).
    if (a.has("coefficient-bytes"))
        p.coefficient_bytes = pipeline::parse_number("coefficient_bytes", a.get("coefficient-bytes"));
    const long long drop = a.get_int("value-drop-bits", 0);
    if (drop < 0 || drop > 10) throw cli::UsageError("--value-drop-bits must be 0 (exact f16) or 1..10 (spec 6.10)");
    p.value_drop_bits = unsigned(drop);
    const std::string wt = a.get("weighting", "channel");
    if (wt == "coefficient") p.weighting = engine::CeilingWeighting::Coefficient;
    else if (wt == "channel") p.weighting = engine::CeilingWeighting::Channel;
    else if (wt == "none") p.weighting = engine::CeilingWeighting::None;
    else throw cli::UsageError("--weighting " + wt + ": expected coefficient, channel or none");
    if (a.has("chroma-weight")) p.chroma_weight = pipeline::parse_number("chroma_weight", a.get("chroma-weight"));
    p.pca = !a.has("no-pca");
    p.ratio_chroma = a.has("ratio-chroma");
    p.normalize = !a.has("no-normalize");
    if (a.has("epsilon")) {
        p.epsilon = float(pipeline::parse_number("epsilon", a.get("epsilon")));
        if (!(p.epsilon > 0) || !std::isfinite(p.epsilon)) throw cli::UsageError("--epsilon must be a finite number > 0");
    }
    const std::string sp = a.get("space", "both");
    if (sp != "both" && sp != "log" && sp != "linear") throw cli::UsageError("--space " + sp + ": expected log, linear or both");
    p.log_space = sp != "linear";
    p.linear_space = sp != "log";
    p.count_dictionaries = !a.has("no-dictionaries");
    const long long cache_mb = a.get_int("cache-mb", 1024);
    if (cache_mb < 0) throw cli::UsageError("--cache-mb must be >= 0");
    p.cache_limit_bytes = uint64_t(cache_mb) << 20;
    const bool json = a.has("json");
    p.log = [](const std::string& s) { std::fprintf(stderr, "ceiling: %s\n", s.c_str()); };

    const std::string spec = a.positional()[0];
    if (spec.rfind("synth:", 0) != 0 && !std::filesystem::exists(spec)) throw IoError(spec + ": no such file or folder");
    const auto src = io::open_source(spec);
    engine::CeilingResult r;
    try {
        r = engine::ceiling(*src, p);
    } catch (const std::invalid_argument& e) {
        throw cli::UsageError(e.what());
    }
    const std::string machine = engine::native_description();
    auto find = [&](engine::CeilingRepresentation rep, bool log) -> const engine::CeilingSeries* {
        for (const auto& s : r.series)
            if (s.representation == rep && s.log == log) return &s;
        return nullptr;
    };
    if (json) {
        std::string o = "{\"source\": " + json::str(r.source) + ", \"machine\": " + json::str(machine) +
                        ", \"width\": " + std::to_string(r.width) + ", \"height\": " + std::to_string(r.height) +
                        ", \"nL\": " + std::to_string(r.nL) + ", \"nV\": " + std::to_string(r.nV) +
                        ", \"m1\": " + std::to_string(r.m1) + ", \"m2\": " + std::to_string(r.m2) +
                        ", \"patches\": " + std::to_string(r.patches) + ", \"overlap\": " + std::to_string(r.overlap) +
                        ", \"stride\": [" + std::to_string(r.stride_x) + ", " + std::to_string(r.stride_y) +
                        "], \"taps_per_texel\": " + json::num(r.taps_per_texel) + ", \"peak\": " + json::num(r.peak) +
                        ", \"overhead_bytes\": " + std::to_string(r.overhead_bytes) +
                        ", \"coefficient_bytes\": " + json::num(p.coefficient_bytes) +
                        ", \"value_drop_bits\": " + std::to_string(p.value_drop_bits) +
                        ", \"weighting\": " + json::str(engine::ceiling_weighting_name(p.weighting)) +
                        ", \"chroma_weight\": " + json::num(p.chroma_weight) +
                        ", \"ratio_chroma\": " + (p.ratio_chroma ? "true" : "false") +
                        ", \"normalize\": " + (p.normalize ? "true" : "false") + ", \"seconds\": " + json::num(r.seconds) +
                        ", \"pca_seconds\": " + json::num(r.pca_seconds) + ", \"pca\": [";
        for (size_t i = 0; i < r.pca.size(); ++i) {
            const auto& q = r.pca[i];
            o += std::string(i ? ", " : "") + "{\"latents\": " + std::to_string(q.latents) +
                 ", \"budget\": " + std::to_string(q.budget) + ", \"bytes\": " + std::to_string(q.model.bytes) +
                 ", \"psnr_rgb\": " + json::num(q.figures.psnr_rgb) +
                 ", \"psnr_log\": " + json::num(q.figures.psnr_log) + ", \"colour_error\": " + json::num(q.figures.colour_error) +
                 ", \"colour_error_weighted\": " + json::num(q.figures.colour_error_weighted) +
                 ", \"delta_e00\": " + json::num(q.figures.delta_e00) + ", \"seam_score\": " + json::num(q.figures.seam_score) + ", \"transform\": " + json::str(engine::pca_transform_name(q.model.transform)) +
                 ", \"allocation\": " + json::str(engine::pca_allocation_name(q.model.allocation)) +
                 ", \"ranks\": [" + std::to_string(q.model.ranks[0]) + ", " + std::to_string(q.model.ranks[1]) +
                 ", " + std::to_string(q.model.ranks[2]) + "]}";
        }
        o += "], \"series\": [";
        for (size_t i = 0; i < r.series.size(); ++i) {
            const auto& s = r.series[i];
            o += std::string(i ? ", " : "") + "{\"representation\": " +
                 json::str(engine::ceiling_representation_name(s.representation)) +
                 ", \"space\": " + json::str(s.log ? "log" : "linear") + ", \"weights\": [" + json::num(s.weights[0]) +
                 ", " + json::num(s.weights[1]) + ", " + json::num(s.weights[2]) +
                 "], \"dictionary_bytes_per_channel\": " + std::to_string(s.dictionary_bytes_per_channel) +
                 ", \"dictionary_bytes\": " + std::to_string(3 * s.dictionary_bytes_per_channel) +
                 ", \"total_coefficients\": " + std::to_string(s.total_coefficients) +
                 ", \"fit_seconds\": " + json::num(s.fit_seconds) + ", \"seconds\": " + json::num(s.seconds) +
                 ", \"points\": [";
            auto points = [&](const std::vector<engine::CeilingPoint>& pts) {
                for (size_t k = 0; k < pts.size(); ++k) {
                    const auto& pt = pts[k];
                    o += std::string(k ? ", " : "") + "{\"latents\": " + std::to_string(pt.latents) +
                         ", \"budget\": " + std::to_string(pt.budget) + ", \"bytes\": " + std::to_string(pt.bytes) +
                         ", \"coefficients\": " + std::to_string(pt.coefficients) + ", \"per_channel\": [" +
                         std::to_string(pt.per_channel[0]) + ", " + std::to_string(pt.per_channel[1]) + ", " +
                         std::to_string(pt.per_channel[2]) + "], \"psnr_rgb\": " + json::num(pt.psnr_rgb) +
                         ", \"psnr_log\": " + json::num(pt.psnr_log) + ", \"colour_error\": " + json::num(pt.colour_error) +
                         ", \"colour_error_weighted\": " + json::num(pt.colour_error_weighted) +
                         ", \"delta_e00\": " + json::num(pt.delta_e00) + ", \"seam_score\": " + json::num(pt.seam_score) +
                         ", \"dictionary_counted\": " + (pt.dictionary_counted ? "true" : "false") +
                         ", \"truncated_dictionary_bytes\": " + std::to_string(pt.truncated_dictionary_bytes) +
                         ", \"used_columns\": [";
                    for (int c = 0; c < 3; ++c)
                        o += std::string(c ? ", " : "") + "[" + std::to_string(pt.used_columns[c][0]) + ", " +
                             std::to_string(pt.used_columns[c][1]) + ", " + std::to_string(pt.used_columns[c][2]) +
                             ", " + std::to_string(pt.used_columns[c][3]) + "]";
                    o += "]}";
                }
            };
            points(s.points);
            o += "], \"counted_points\": [";
            points(s.counted_points);
            o += "]}";
        }
        o += "]}";
        std::printf("%s\n", o.c_str());
        return cli::kOk;
    }
    std::printf("ceiling of %s: %u x %u texels, %u x %u directions, %ux%u patches (%u), peak %.6g%s; %s\n",
                r.source.c_str(), r.width, r.height, r.nL, r.nV, r.m1, r.m2, r.patches, r.peak,
                p.normalize ? "" : ", not normalised per pair", machine.c_str());
    if (r.overlap)
        std::printf("overlapping patches: overlap %u, stride %u x %u, %.3f taps per texel (decode cost: taps x terms)\n",
                    r.overlap, r.stride_x, r.stride_y, r.taps_per_texel);
    std::printf("K = 1 fitted HOSVD, global allocation (%s), bytes = %llu (membership + counts) + %s per coefficient%s,"
                " dictionaries not counted\n",
                p.weighting == engine::CeilingWeighting::Coefficient ? "weighted by each coefficient's linear-RGB energy"
                : p.weighting == engine::CeilingWeighting::Channel ? "weighted by the channel's linear-RGB sensitivity"
                                                                    : "unweighted, normalised space",
                (unsigned long long)r.overhead_bytes, json::num(p.coefficient_bytes).c_str(),
                p.value_drop_bits ? (", values as LAYQ codes, d = " + std::to_string(p.value_drop_bits)).c_str() : "");
    // One row per budget: PCA, then A-log, A-lin, B-log, B-lin from `points_of` (uncounted or counted).
    using Points = std::vector<engine::CeilingPoint>;
    const auto cells_of = [&](size_t i, const Points engine::CeilingSeries::*points_of, uint64_t* coeffs) {
        std::string cells;
        char b[32];
        if (!r.pca.empty()) std::snprintf(b, sizeof b, " %8.2f", r.pca[i].figures.psnr_rgb);
        else std::snprintf(b, sizeof b, " %8s", "-");
        cells += b;
        for (auto rep : {engine::CeilingRepresentation::Separable, engine::CeilingRepresentation::JointAngular})
            for (bool log : {true, false}) {
                const auto* s = find(rep, log);
                const Points* pts = s ? &(s->*points_of) : nullptr;
                if (pts && i < pts->size()) {
                    if (coeffs) *coeffs = (*pts)[i].coefficients;
                    std::snprintf(b, sizeof b, " %8.2f", (*pts)[i].psnr_rgb);
                } else {
                    std::snprintf(b, sizeof b, " %8s", "-");
                }
                cells += b;
            }
        return cells;
    };
    std::printf("%8s %10s %10s %8s %8s %8s %8s %8s\n", "latents", "budget B", "coeffs", "PCA", "A-log", "A-lin",
                "B-log", "B-lin");
    for (size_t i = 0; i < p.latents.size(); ++i) {
        uint64_t coeffs = 0;
        const std::string cells = cells_of(i, &engine::CeilingSeries::points, &coeffs);
        std::printf("%8u %10llu %10llu%s\n", p.latents[i], 2ull * r.width * r.height * p.latents[i],
                    (unsigned long long)coeffs, cells.c_str());
    }
    bool any_counted = false;
    for (const auto& s : r.series) any_counted |= !s.counted_points.empty();
    if (any_counted) {
        std::printf("all bytes counted: the same with each basis truncated to the columns the kept coefficients use\n");
        std::printf("%8s %10s %8s %8s %8s %8s %8s\n", "latents", "budget B", "PCA", "A-log", "A-lin", "B-log", "B-lin");
        for (size_t i = 0; i < p.latents.size(); ++i)
            std::printf("%8u %10llu%s\n", p.latents[i], 2ull * r.width * r.height * p.latents[i],
                        cells_of(i, &engine::CeilingSeries::counted_points, nullptr).c_str());
    }
    for (const auto& s : r.series)
        std::printf("%s %s: dictionaries %llu bytes per channel (%llu for Y, U, V), weights %.4g %.4g %.4g, %.1f s\n",
                    engine::ceiling_representation_name(s.representation), s.log ? "log" : "linear",
                    (unsigned long long)s.dictionary_bytes_per_channel,
                    (unsigned long long)(3 * s.dictionary_bytes_per_channel), s.weights[0], s.weights[1], s.weights[2],
                    s.seconds);
    for (const auto& s : r.series) {
        std::printf("%s %s: seam score", engine::ceiling_representation_name(s.representation), s.log ? "log" : "linear");
        for (const auto& pt : s.points) std::printf(" %.4f", pt.seam_score);
        std::printf(", u'v' error");
        for (const auto& pt : s.points) std::printf(" %.4f", pt.colour_error);
        std::printf(" (one per budget)\n");
    }
    for (const auto& s : r.series)
        for (const auto* pts : {&s.points, &s.counted_points})
            for (const auto& pt : *pts)
            std::printf("%s %s %llu coefficients%s: columns used Y %u,%u,%u,%u U %u,%u,%u,%u V %u,%u,%u,%u; "
                        "dictionaries truncated to them %llu bytes\n",
                        engine::ceiling_representation_name(s.representation), s.log ? "log" : "linear",
                        (unsigned long long)pt.coefficients, pt.dictionary_counted ? " (dictionaries counted)" : "",
                        pt.used_columns[0][0], pt.used_columns[0][1],
                        pt.used_columns[0][2], pt.used_columns[0][3], pt.used_columns[1][0], pt.used_columns[1][1],
                        pt.used_columns[1][2], pt.used_columns[1][3], pt.used_columns[2][0], pt.used_columns[2][1],
                        pt.used_columns[2][2], pt.used_columns[2][3], (unsigned long long)pt.truncated_dictionary_bytes);
    for (const auto& q : r.pca)
        std::printf("PCA at %u latents: %s %s, ranks %u,%u,%u, %llu bytes\n", q.latents,
                    engine::pca_transform_name(q.model.transform), engine::pca_allocation_name(q.model.allocation),
                    q.model.ranks[0], q.model.ranks[1], q.model.ranks[2], (unsigned long long)q.model.bytes);
    return cli::kOk;
}

}  // namespace btfz::cmd
