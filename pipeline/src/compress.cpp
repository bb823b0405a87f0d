// compress: source -> pre-processing -> patch batches -> engine (Algorithm 2) -> .btfz writer.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <sstream>

#include <unistd.h>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/border_refit.hpp"
#include "btfz/engine/budget.hpp"
#include "btfz/engine/compare.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/atomic_file.hpp"
#include "btfz/half.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "tiles.hpp"


namespace btfz::pipeline {

namespace {

const std::string kSlots = "YUV";

std::string pre_name(bool log, bool yuv, bool normalize) {
    return std::string(log ? " log" : " linear (no log)") + (yuv ? ", YUV" : ", RGB") +
           (normalize ? ", normalised" : ", not normalised");
}

std::string shape_text(const Shape& s) {
    return std::to_string(s.m1) + "x" + std::to_string(s.m2) + "x" + std::to_string(s.nL) + "x" + std::to_string(s.nV);
}

// One channel of a material's patches as a training set (the HOSVD fit of --joint-rank reads it).
class ChannelPatches final : public engine::TrainingSet {
public:
    ChannelPatches(const io::PatchStream& s, uint32_t slot) : s_(s), slot_(slot) {}
    Shape shape() const override { return s_.shape(); }
    uint64_t count() const override { return s_.patch_count(); }
    void read(uint64_t first, uint32_t n, float* out) override {
        float* o[3] = {nullptr, nullptr, nullptr};
        o[slot_] = out;
        s_.read(uint32_t(first), n, o[0], o[1], o[2]);
    }

private:
    const io::PatchStream& s_;
    uint32_t slot_;
};

double snr(double energy, double error) { return 10 * std::log10(energy / std::max(error, 1e-300)); }

// Removes a scratch file when it goes out of scope.
struct ScratchFile {
    std::string path;
    ~ScratchFile() {
        if (!path.empty()) {
            std::error_code ec;
            std::filesystem::remove(path, ec);
        }
    }
};


// CompressParams::border_refit_auto: the plain file and refitted ones at B = 1, 2, 4, 8, 16 in turn
// (fit_at(B): the file refitted with weight B and fitted to the budget),
// each decoded and measured (seam score, decoded minus source, and PSNR) over seam_pairs random
// pairs, seed 1, as `btfz compare` draws them. At the first weight that meets seam_target, one more
// try at the midpoint below it; of the files that meet the target the one with the highest PSNR is
// kept, else the one with the lowest score. Returns the weight kept (0: the plain file) and leaves
// its file in `fit`. A seam score that is not a number (no border or no interior) keeps the plain file.
double choose_border_refit(const io::Source& src, const engine::BudgetFit& plain,
                           const std::function<engine::BudgetFit(double)>& fit_at, const std::string& ens_dir,
                           const CompressParams& prm, engine::BudgetFit& fit,
                           std::vector<CompressReport::RefitTrial>& trials,
                           const std::function<void(const std::string&)>& note) {
    const engine::PairImages img(src, uint64_t(1) << 30);
    const std::vector<uint32_t> pairs = engine::choose_pairs(img.pairs(), prm.seam_pairs, 1);
    const double peak = engine::source_percentile(img, pairs, 99.9);
    if (!(peak > 0))
        throw std::runtime_error(src.describe() + ": the 99.9th percentile of the source is " + json::num(peak) +
                                 ", so border_refit auto has no seam score to measure (a black source)");
    auto measure = [&](const engine::BudgetFit& f, double B) {
        const Material back = read_material_memory(f.bytes.data(), f.bytes.size(), {}, ens_dir);
        const engine::QualityFigures q = engine::measure_material(img, pairs, peak, back, Evaluator(back), f.bytes.size());
        trials.push_back({B, uint64_t(f.bytes.size()), q.psnr_rgb, q.seam_score});
        note("border weight " + json::num(B) + ": " + std::to_string(f.bytes.size()) + " bytes, PSNR " +
             json::num(q.psnr_rgb) + " dB, seam score " + json::num(q.seam_score) + " over " +
             std::to_string(pairs.size()) + " pairs (target " + json::num(prm.seam_target) + ")");
        return q;
    };
    const engine::QualityFigures q0 = measure(plain, 0);
    fit = plain;
    if (!(q0.seam_score > prm.seam_target)) return 0;  // met, or no score (NaN)
    // met: the highest PSNR among the files within the target; low: the lowest score.
    double met_b = -1, met_psnr = 0, low_b = 0, low_score = q0.seam_score;
    engine::BudgetFit met, low = plain;
    auto consider = [&](engine::BudgetFit&& f, double B, const engine::QualityFigures& q) {
        const bool ok = q.seam_score <= prm.seam_target;
        if (ok && (met_b < 0 || q.psnr_rgb > met_psnr)) {
            met_b = B;
            met_psnr = q.psnr_rgb;
            met = f;
        }
        if (q.seam_score < low_score) {
            low_b = B;
            low_score = q.seam_score;
            low = std::move(f);
        }
        return ok;
    };
    double below = 0;  // the largest weight tried that missed the target
    for (double B : {1.0, 2.0, 4.0, 8.0, 16.0}) {
        engine::BudgetFit f = fit_at(B);
        const engine::QualityFigures q = measure(f, B);
        if (consider(std::move(f), B, q)) {
            const double mid = 0.5 * (below + B);
            engine::BudgetFit fm = fit_at(mid);
            const engine::QualityFigures qm = measure(fm, mid);
            consider(std::move(fm), mid, qm);
            break;
        }
        below = B;
    }
    if (met_b >= 0) {
        fit = std::move(met);
        return met_b;
    }
    fit = std::move(low);
    return low_b;
}

}  // namespace

void CompressParams::validate() const {
    if (budget_latents && budget_bytes)
        throw ParamError("budget_latents", "{budget_latents} and {budget_bytes} are exclusive: give one budget");
    if (budgeted() && tau)
        throw ParamError("tau", std::string("{tau} and {budget_") + (budget_latents ? "latents" : "bytes") +
                                    "} are exclusive: a budget chooses the coefficient counts itself");
    if (budget_latents) {
        const double n = *budget_latents;
        if (!(n > 0) || !std::isfinite(n)) {
            std::ostringstream v;
            v << n;
            throw ParamError("budget_latents", "{budget_latents} " + v.str() + " must be a finite number > 0");
        }
    }
    if (budget_bytes && *budget_bytes == 0) throw ParamError("budget_bytes", "{budget_bytes} 0 must be > 0");
    if (zstd_level < 1 || zstd_level > 22)
        throw ParamError("zstd_level", "{zstd_level} " + std::to_string(zstd_level) + " must be 1..22 (zstd's levels)");
    if (value_drop_bits && *value_drop_bits > 10)
        throw ParamError("value_drop_bits", "{value_drop_bits} " + std::to_string(*value_drop_bits) +
                                                " must be 0 (exact f16 values) or 1..10 (spec 6.10)");
    if (value_drop_bits && *value_drop_bits && stream_encoding != StreamEncoding::Layered)
        throw ParamError("value_drop_bits", "{value_drop_bits} quantises the layered value stream (LAYQ, spec 6.10); "
                                            "it does not apply to plain streams");
    if (joint_rank) {
        if (!ensemble.empty())
            throw ParamError("joint_rank", "{joint_rank} fits the material's own dictionaries; with {ensemble} the "
                                           "ensemble's kind is used (leave {joint_rank} out)");
        if (dicts) throw ParamError("joint_rank", "{joint_rank} fits one dictionary per channel (K = 1); {dicts} does not apply");
        if (link_ensemble) throw ParamError("link_ensemble", "{link_ensemble} needs {ensemble}; {joint_rank} embeds its fitted dictionaries");
    }
    if (!budgeted()) {
        if (budget_weights) throw ParamError("budget_weights", "{budget_weights} needs {budget_latents} or {budget_bytes}");
        if (budget_tau_max) throw ParamError("budget_tau_max", "{budget_tau_max} needs {budget_latents} or {budget_bytes}");
        if (!budget_space.empty()) throw ParamError("budget_space", "{budget_space} needs {budget_latents} or {budget_bytes}");
        if (budget_chroma != 1) throw ParamError("budget_chroma", "{budget_chroma} needs {budget_latents} or {budget_bytes}");
        if (budget_border != 0) throw ParamError("budget_border", "{budget_border} needs {budget_latents} or {budget_bytes}");
        if (border_refit != 0) throw ParamError("border_refit", "{border_refit} needs {budget_latents} or {budget_bytes}");
        if (border_refit_auto)
            throw ParamError("border_refit", "{border_refit} auto needs {budget_latents} or {budget_bytes}");
    }
    if (budget_weights) {
        if (!budget_space.empty())
            throw ParamError("budget_space", "{budget_space} and {budget_weights} are exclusive: give one");
        for (double w : *budget_weights)
            if (!(w > 0) || !std::isfinite(w)) {
                std::ostringstream v;
                v << w;
                throw ParamError("budget_weights", "{budget_weights}: '" + v.str() + "' must be a finite number > 0");
            }
    }
    if (!(budget_chroma > 0) || !std::isfinite(budget_chroma)) {
        std::ostringstream v;
        v << budget_chroma;
        throw ParamError("budget_chroma", "{budget_chroma} " + v.str() + " must be a finite number > 0");
    }
    if (!(budget_border >= 0) || !std::isfinite(budget_border)) {
        std::ostringstream v;
        v << budget_border;
        throw ParamError("budget_border", "{budget_border} " + v.str() + " must be a finite number >= 0");
    }
    if (!(border_refit >= 0) || !std::isfinite(border_refit)) {
        std::ostringstream v;
        v << border_refit;
        throw ParamError("border_refit", "{border_refit} " + v.str() + " must be a finite number >= 0");
    }
    if (border_refit_auto && border_refit != 0)
        throw ParamError("border_refit", "{border_refit} is either a weight or auto, not both");
    if (!(seam_target >= 0) || !std::isfinite(seam_target)) {
        std::ostringstream v;
        v << seam_target;
        throw ParamError("seam_target", "{seam_target} " + v.str() + " must be a finite number >= 0");
    }
    if (seam_pairs == 0) throw ParamError("seam_pairs", "{seam_pairs} must be at least 1");
    if (!border_refit_auto && (seam_target != 0.04 || seam_pairs != 100))
        throw ParamError(seam_target != 0.04 ? "seam_target" : "seam_pairs",
                         std::string(seam_target != 0.04 ? "{seam_target}" : "{seam_pairs}") +
                             " is for {border_refit} auto");
    if (chroma_offset) {
        check_positive("chroma_offset", *chroma_offset);
        if (!(float(*chroma_offset) > 0)) {  // the file's log_epsilon is a float
            std::ostringstream v;
            v << *chroma_offset;
            throw ParamError("chroma_offset", "{chroma_offset} " + v.str() + " must be a finite number > 0 as a float");
        }
        if (!ratio_chroma || !*ratio_chroma)
            throw ParamError("chroma_offset", "{chroma_offset} is the ratio-chroma offset e (spec 6.11): it needs "
                                              "{ratio_chroma} on (the command line's --chroma ratio)");
        if (!ensemble.empty())
            throw ParamError("chroma_offset", "{chroma_offset}: {ensemble} fixes the working space it was trained in; "
                                              "the offset is for the material's own or random dictionaries");
    }
    if (border_refit_auto && parse_channels("channels", channels).size() != 3)
        throw ParamError("border_refit", "{border_refit} auto measures seams in RGB: it needs {channels} YUV");
    if (!budget_space.empty() && budget_space != "log-rgb" && budget_space != "normalised" && budget_space != "linear-rgb")
        throw ParamError("budget_space", "{budget_space} '" + budget_space + "': expected log-rgb, normalised or linear-rgb");
    if (budget_tau_max) check_tau("budget_tau_max", budget_tau_max);
    if (tau)
        for (uint32_t t : *tau) check_tau("tau", t);
    if (!(epsilon >= 0) || !std::isfinite(epsilon)) {
        std::ostringstream v;
        v << epsilon;
        throw ParamError("epsilon", "{epsilon} " + v.str() + " must be >= 0");
    }
    parse_channels("channels", channels);
    for (uint32_t v : patch)
        if (v < 1 || v > kPatchMax)
            throw ParamError("patch", "{patch} " + std::to_string(patch[0]) + "x" + std::to_string(patch[1]) +
                                          ": sides must be 1.." + std::to_string(kPatchMax));
    for (uint32_t v : tile)
        if (v < 1 || v > kTileMax)
            throw ParamError("tile", "{tile} " + std::to_string(tile[0]) + "x" + std::to_string(tile[1]) +
                                         ": sides must be 1.." + std::to_string(kTileMax));
    if (link_ensemble && ensemble.empty())
        throw ParamError("link_ensemble", "{link_ensemble} needs {ensemble} FILE (the file to name)");
    if (!ensemble.empty()) {
        if (dicts) throw ParamError("dicts", "{dicts} applies to random dictionaries; it conflicts with {ensemble}");
        if (seed) throw ParamError("seed", "{seed} applies to random dictionaries; it conflicts with {ensemble}");
    }
    if (dicts) check_K("dicts", *dicts);
}

std::string CompressReport::json() const {
    using json::num;
    std::ostringstream o;
    o << "{\n  \"file\": " << json::str(file) << ",\n  \"width\": " << width << ",\n  \"height\": " << height
      << ",\n  \"patches\": " << patches << ",\n  \"K\": " << K << ",\n  \"bytes\": " << bytes
      << ",\n  \"bytes_per_texel\": " << num(double(bytes) / (double(width) * height))
      << ",\n  \"latents_per_texel\": " << num(double(bytes) / (2.0 * width * height))
      << ",\n  \"dictionaries_embedded\": " << (dictionaries_embedded ? "true" : "false")
      << ",\n  \"bytes_with_dictionaries\": " << bytes_with_dictionaries
      << ",\n  \"bytes_without_dictionaries\": " << bytes_without_dictionaries
      << ",\n  \"latents_per_texel_without_dictionaries\": "
      << num(double(bytes_without_dictionaries) / (2.0 * width * height))
      << ",\n  \"ensemble_file_bytes\": " << ensemble_file_bytes << ",\n  \"streamed\": " << (streamed ? "true" : "false")
      << ",\n  \"zstd_level\": " << zstd_level;
    if (budgeted)
        o << ",\n  \"budget_bytes\": " << budget_bytes << ",\n  \"budget_space\": " << json::str(budget_space)
          << ",\n  \"budget_latents_per_texel\": " << num(double(budget_bytes) / (2.0 * width * height))
          << ",\n  \"budget_used\": " << num(double(bytes) / double(budget_bytes))
          << ",\n  \"empty_file_bytes\": " << empty_file_bytes << ",\n  \"tau_max\": " << tau_max
          << ",\n  \"candidates\": " << candidates << ",\n  \"files_measured\": " << files_measured
          << ",\n  \"pool_exhausted\": " << (pool_exhausted ? "true" : "false")
          << ",\n  \"lists_at_tau_max\": " << lists_at_tau_max << ",\n  \"encodings\": " << encodings
          << ",\n  \"final_files\": " << final_files << ",\n  \"search_kept\": " << search_kept
          << ",\n  \"threshold\": " << num(threshold)
          << ",\n  \"weighted_error\": " << num(weighted_error)
          << ",\n  \"border_refit\": " << num(border_refit);
    if (!refit_trials.empty()) {
        o << ",\n  \"seam_target\": " << num(seam_target) << ",\n  \"refit_trials\": [";
        for (size_t i = 0; i < refit_trials.size(); ++i) {
            const RefitTrial& t = refit_trials[i];
            o << (i ? ", " : "") << "{\"border_refit\": " << num(t.border_refit) << ", \"bytes\": " << t.bytes
              << ", \"psnr_rgb\": " << num(t.psnr_rgb) << ", \"seam_score\": " << num(t.seam_score) << "}";
        }
        o << "]";
    }
    o << ",\n  \"error_measured_on\": " << json::str(error_measured_on) << ",\n  \"snr_db\": " << num(snr_db)
      << ",\n  \"channels\": [";
    uint64_t all = 0;
    for (size_t i = 0; i < channels.size(); ++i) {
        const auto& c = channels[i];
        all += c.coefficients;
        o << (i ? ",\n" : "\n") << "    {\"name\": \"" << c.name << "\", \"tau\": " << c.tau
          << ", \"coefficients\": " << c.coefficients
          << ", \"coefficients_per_patch\": " << num(double(c.coefficients) / std::max(patches, 1u));
        if (budgeted) o << ", \"weight\": " << num(weights[c.slot]) << ", \"cap\": " << c.cap;
        o << ", \"error\": " << num(c.error) << ", \"energy\": " << num(c.energy) << ", \"snr_db\": " << num(c.snr_db)
          << ", \"reached\": " << c.reached << "}";
    }
    o << "\n  ],\n  \"coefficients\": " << all << ",\n  \"device\": " << json::str(device)
      << ",\n  \"seconds\": " << num(seconds) << "\n}\n";
    return o.str();
}

CompressReport compress(const std::string& source, const std::string& out, const CompressParams& params,
                        const CompressHooks& hooks) {
    params.validate();
    auto src = io::open_source(source);
    return compress(*src, out, params, hooks);
}

CompressReport compress(io::Source& src, const std::string& out_path, const CompressParams& prm,
                        const CompressHooks& hooks) {
    prm.validate();
    const auto note = [&](const std::string& s) {
        if (hooks.note) hooks.note(s);
    };
    const auto t0 = std::chrono::steady_clock::now();
    const uint32_t m1 = prm.patch[0], m2 = prm.patch[1];
    const std::string names = parse_channels("channels", prm.channels);
    const bool budgeted = prm.budgeted();
    const uint64_t texels = uint64_t(src.width()) * src.height();
    if (texels == 0) throw std::invalid_argument(src.describe() + ": the source has no texels");
    uint64_t budget = 0;
    if (prm.budget_latents) {
        const double bytes = std::floor(*prm.budget_latents * 2.0 * double(texels));
        if (bytes < 1 || bytes > 9e18) {
            std::ostringstream v;
            v << *prm.budget_latents;
            throw ParamError("budget_latents", "{budget_latents} " + v.str() + " gives " + json::num(bytes) +
                                                   " bytes for " + std::to_string(texels) + " texels");
        }
        budget = uint64_t(bytes);
    } else if (prm.budget_bytes) {
        budget = *prm.budget_bytes;
    }

    // Which ensemble: the given one, else the shipped default for this shape unless dicts/seed ask
    // for random dictionaries. An ensemble's training records its pre-processing; the data must be
    // in the same space for its dictionaries to fit.
    io::PreprocessOptions po;
    po.log = prm.log.value_or(true);
    po.yuv = prm.yuv.value_or(true);
    po.normalize = prm.normalize.value_or(true);
    const auto agrees = [&](bool l, bool y, bool n) {
        return (!prm.log || *prm.log == l) && (!prm.yuv || *prm.yuv == y) && (!prm.normalize || *prm.normalize == n);
    };
    std::string ens_path = prm.ensemble;
    const Shape probe{m1, m2, uint32_t(src.lights().size()), uint32_t(src.views().size())};
    if (ens_path.empty() && !prm.dicts && !prm.seed && !prm.joint_rank && prm.default_ensemble) {
        if (auto d = io::find_default_ensemble(probe)) {
            if (agrees(d->pre.log, d->pre.yuv, d->pre.normalize)) {
                ens_path = d->path;
                note("default ensemble " + d->path + " (" + d->description + ")");
            } else {
                note("the default ensemble for " + shape_text(probe) +
                     " was trained with other pre-processing; using random dictionaries");
            }
        }
    }
    EnsembleSet ens;
    const bool from_file = !ens_path.empty();
    if (from_file) {
        ens = read_ensemble(ens_path);
        if (const auto ep = io::ensemble_preprocess(ens.training_json)) {
            if (!agrees(ep->log, ep->yuv, ep->normalize))
                throw ParamError("log", ens_path + " was trained with" + pre_name(ep->log, ep->yuv, ep->normalize) +
                                            "; the parameters ask for" + pre_name(po.log, po.yuv, po.normalize) +
                                            " (leave {log}, {yuv} and {normalize} unset to follow the ensemble)");
            po.log = ep->log;
            po.yuv = ep->yuv;
            po.normalize = ep->normalize;
            po.ratio_chroma = ep->ratio_chroma;
        }
    }
    // The material's own dictionaries in the linear space with a budget: no per-pair normalisation
    // unless asked for. The squared error coded is then linear RGB's, which PSNR measures; own joint
    // bases at 32 latents, 60 x 60, YUV and ratio chroma: +0.5 to +12.6 dB on the four presets, and
    // +7.9 dB for brushed metal at 400 x 400 and 64 latents (README, "The per-pair normalisation").
    if (prm.own_dictionaries() && !po.log && !prm.normalize && budgeted) po.normalize = false;
    const uint64_t patches64 = uint64_t((src.width() + m1 - 1) / m1) * ((src.height() + m2 - 1) / m2);
    if (patches64 > 0xffffffffull) throw std::invalid_argument(src.describe() + ": more than 2^32 patches");
    if (prm.ratio_chroma) po.ratio_chroma = *prm.ratio_chroma;
    if (po.ratio_chroma && !po.yuv) throw ParamError("ratio_chroma", "{ratio_chroma} needs the YUV transform (leave {yuv} on)");
    if (prm.chroma_offset) po.log_epsilon = float(*prm.chroma_offset);  // validate(): ratio chroma, no ensemble
    note(src.describe() + ", statistics pass...");
    // Spec 6.12: with the f16 table (NRMH) the encoder normalises with the rounded statistics, those a
    // reader decodes, so decode(encode(x)) holds for the file as written.
    bool norm_half = false;  // the file stores NRMH
    const Preprocess pre = [&] {
        Preprocess p = io::compute_statistics(src, po);
        if (!p.normalize || prm.norm_encoding() != NormTable::F16) return p;
        const std::string why = norm_table_f16_problem(p);
        if (why.empty()) {
            norm_half = true;
            return norm_table_f16(p);
        }
        if (prm.norm_table) throw ParamError("norm_table", "{norm_table} f16: " + src.describe() + ": " + why);
        note(src.describe() + ": " + why + "; writing the f32 table");
        return p;
    }();
    // epsilon is a threshold per element of the normalised space. Without the normalisation a
    // squared error there is one here divided by the pair's variance, so the threshold here is
    // epsilon times the mean per-pair variance (one more statistics pass). Taken as given, 1e-5
    // stopped the chroma lists of a dark material early: leather (200 x 200, 32 latents) kept 9 U
    // coefficients a patch, 386 of 400 patches "within epsilon", whatever the chroma weight.
    const double epsilon = [&] {
        if (pre.normalize) return prm.epsilon;
        io::PreprocessOptions with = po;
        with.normalize = true;
        const Preprocess stats = io::compute_statistics(src, with);
        double var = 0;
        for (float s : stats.stddev) var += double(s) * s;
        return stats.stddev.empty() ? prm.epsilon : prm.epsilon * var / double(stats.stddev.size());
    }();
    // Spec 6.10: quantised values by default only in the linear working space (CompressParams).
    const uint32_t drop_bits = prm.drop_bits(po.log);
    io::PatchStream stream(src, pre, m1, m2);
    const Shape shape = stream.shape();
    const uint64_t N = shape.size();
    if (N >= kMaxShapeSize)
        throw ParamError("patch", "data point size m1*m2*nL*nV = " + std::to_string(N) +
                                      " must be < 2^24 (3-byte locations); use a smaller {patch}");
    if (prm.joint_rank)
        for (char nm : names) {
            const uint32_t r = (*prm.joint_rank)[kSlots.find(nm)];
            if (r > uint64_t(shape.nL) * shape.nV)
                throw ParamError("joint_rank", "{joint_rank} " + std::to_string(r) + " for channel " + std::string(1, nm) +
                                                   " must be in 0.." + std::to_string(uint64_t(shape.nL) * shape.nV) +
                                                   " (0 separable; nL*nV light-view pairs of " + src.describe() + ")");
        }
    // The HOSVD fit's kinds, for messages and the settings: "Y joint rank 128, U separable, V separable".
    const auto hosvd_text = [&] {
        std::string o = "HOSVD of the material (";
        for (size_t i = 0; i < names.size(); ++i) {
            const uint32_t r = (*prm.joint_rank)[kSlots.find(names[i])];
            o += std::string(i ? ", " : "") + names[i] + (r ? " joint rank " + std::to_string(r) : std::string(" separable"));
        }
        return o + ")";
    };

    std::array<double, 3> weights{};
    std::vector<std::array<double, 3>> patch_weights;
    const std::string space = prm.budget_weights      ? "custom"
                              : !prm.budget_space.empty() ? prm.budget_space
                              : po.ratio_chroma           ? "linear-rgb"
                                                          : "log-rgb";
    if (budgeted) {
        if (prm.budget_weights) {
            weights = *prm.budget_weights;
        } else if (space == "normalised") {
            weights = {1, 1, 1};
        } else if (space == "linear-rgb") {
            // Reported as the mean over patches; the allocation uses each patch's own.
            note("linear-RGB weights pass...");
            patch_weights = engine::linear_rgb_patch_weights(src, pre, m1, m2);
            for (const auto& w : patch_weights)
                for (int c = 0; c < 3; ++c) weights[c] += w[c] / double(patch_weights.size());
        } else {
            weights = engine::log_rgb_channel_weights(pre);
        }
        if (prm.budget_chroma != 1 && pre.yuv) {  // chroma slots only exist in YUV
            for (int c = 1; c < 3; ++c) weights[c] *= prm.budget_chroma;
            for (auto& w : patch_weights)
                for (int c = 1; c < 3; ++c) w[c] *= prm.budget_chroma;
        }
    }

    // Dictionaries: from an ensemble file (fp16 as stored: errors by the Gram model) or random.
    const std::array<uint32_t, 3> taus = prm.tau.value_or(std::array<uint32_t, 3>{885, 64, 64});
    const uint32_t K = prm.dicts.value_or(8);
    const uint64_t seed = prm.seed.value_or(1);
    std::vector<engine::ChannelPlan> plan;
    uint32_t ensemble_K = 0;
    for (char nm : names) {
        engine::ChannelPlan cp;
        cp.name = nm;
        cp.slot = uint32_t(kSlots.find(nm));
        if (from_file) {
            const EnsembleChannel* found = nullptr;
            for (const auto& c : ens.channels)
                if (c.name == nm) found = &c;
            if (!found)
                throw ParamError("channels", ens_path + ": has no dictionaries for channel " + std::string(1, nm) +
                                                 " (choose {channels})");
            cp.ensemble = found->ensemble;
            cp.ensemble_is_fp16 = true;
            cp.params.error_model = ErrorModel::Gram;
        } else if (prm.joint_rank) {
            // The material's own K = 1 HOSVD of the channel's kind, in fp16 as the file stores it
            // (errors by the Gram model, as for an ensemble read from a file).
            const uint32_t rank = (*prm.joint_rank)[cp.slot];
            note("channel " + std::string(1, nm) + ": fitting " +
                 (rank ? "a joint basis of rank " + std::to_string(rank) : std::string("separable dictionaries")) +
                 " (HOSVD of the material's patches)...");
            ChannelPatches data(stream, cp.slot);
            cp.ensemble = rank ? engine::hosvd_joint_ensemble(data, rank, seed) : engine::hosvd_separable_ensemble(data);
            for (auto& mode : cp.ensemble.mode)
                for (auto& v : mode) v = half_to_float(float_to_half(v));
            cp.ensemble_is_fp16 = true;
            cp.params.error_model = ErrorModel::Gram;
        } else {
            cp.ensemble = engine::random_orthonormal_ensemble(K, shape, seed * 3 + cp.slot);
            cp.params.error_model = ErrorModel::Energy;
        }
        if (ensemble_K && cp.ensemble.K != ensemble_K)
            throw std::invalid_argument(ens_path + ": channels use different K; btfz files have one K");
        // Channels may differ in kind (spec 6.9: the kind is per channel record).
        ensemble_K = cp.ensemble.K;
        // Capped at the core size: the data-point size, or m1 m2 r for joint dictionaries.
        cp.params.tau = uint32_t(std::min<uint64_t>(taus[cp.slot], cp.ensemble.core_size()));
        cp.params.epsilon = float(epsilon);
        cp.params.early_stop = prm.early_stop;
        plan.push_back(std::move(cp));
    }
    if (from_file && plan[0].ensemble.shape != shape)
        throw std::invalid_argument(ens_path + ": dictionaries of shape " + shape_text(plan[0].ensemble.shape) +
                                    " do not match the source's data points " + shape_text(shape) +
                                    " (patch x lights x views)");

    const uint32_t P = stream.patch_count();
    Material m;
    m.width = src.width();
    m.height = src.height();
    m.m1 = m1;
    m.m2 = m2;
    m.lights = src.lights();
    m.views = src.views();
    m.pre = pre;
    m.K = ensemble_K;
    m.writer = std::string("btfz ") + BTFZ_VERSION_STRING;
    WriteOptions wo;
    wo.tile_patches_x = prm.tile[0];
    wo.tile_patches_y = prm.tile[1];
    if (prm.link_ensemble) wo.external_ensemble = prm.ensemble;
    wo.streams = prm.stream_encoding;
    wo.value_drop_bits = drop_bits;
    wo.norm_table = norm_half ? NormTable::F16 : NormTable::F32;
    wo.zstd_level = prm.zstd_level;  // the file's; a budget's search measures at `search` (fit_budget)
    WriteOptions search = wo;
    search.zstd_level = std::min(prm.zstd_level, kSearchZstdLevel);

    uint32_t batch = prm.batch ? prm.batch : uint32_t(std::max<uint64_t>(1, (64ull << 20) / (N * 4 * (3 + ensemble_K))));
    batch = std::min(batch, P);

    std::unique_ptr<engine::Backend> dev;
    bool joint = false;
    std::string kinds;  // "Y joint rank 128, U separable, V separable"
    for (const auto& cp : plan) {
        joint |= cp.ensemble.joint();
        kinds += std::string(kinds.empty() ? "" : ", ") + cp.name +
                 (cp.ensemble.joint() ? " joint rank " + std::to_string(cp.ensemble.joint_rank) : std::string(" separable"));
    }
    if (!prm.reference) dev = std::make_unique<engine::Backend>(prm.device);
    if (joint && dev && prm.device.empty()) note("joint angular dictionaries (" + kinds + "): " + dev->reason());
    const std::string device = dev ? dev->name() : std::string("cpu-reference");
    auto make = [&]() { return dev ? dev->make_kernels() : engine::make_reference_kernels(); };
    double refit_b = prm.border_refit;  // the border weight the settings record (border_refit_auto: each tried)
    // Writer settings (META); with a budget they take part in the size, so they are known first.
    auto settings_json = [&](uint32_t tau_max) {
        std::ostringstream o;
        o << "{\"source\": " << json::str(src.describe()) << ", \"device\": " << json::str(device)
          << ", \"ensemble\": "
          << json::str(from_file ? ens_path
                                 : prm.joint_rank ? hosvd_text() : "random orthonormal, seed " + std::to_string(seed))
          << ", \"epsilon\": " << prm.epsilon << ", \"early_stop\": " << (prm.early_stop ? "true" : "false")
          << ", \"batch\": " << batch;
        if (!pre.normalize) o << ", \"epsilon_not_normalised\": " << epsilon;  // the threshold used, above
        if (drop_bits) o << ", \"value_drop_bits\": " << drop_bits;  // spec 6.10
        if (norm_half) o << ", \"norm_table\": \"f16\"";  // spec 6.12
        o << ", \"zstd_level\": " << prm.zstd_level;
        if (budgeted)
            o << ", \"budget_bytes\": " << budget << ", \"budget_tau_max\": " << tau_max << ", \"budget_space\": \""
              << space << "\", \"budget_weights\": [" << json::num(weights[0]) << ", " << json::num(weights[1]) << ", "
              << json::num(weights[2]) << "]";
        if (prm.budget_border > 0) o << ", \"budget_border\": " << json::num(prm.budget_border);
        if (refit_b > 0) o << ", \"border_refit\": " << json::num(refit_b);
        if (prm.border_refit_auto)
            o << ", \"border_refit_auto\": {\"seam_target\": " << json::num(prm.seam_target)
              << ", \"seam_pairs\": " << prm.seam_pairs << "}";
        o << "}";
        return o.str();
    };
    m.settings = settings_json(0);

    // The same material with no coefficients: the least any budget must allow, and (written the
    // other way, dictionaries embedded or named) the difference between the two ways of counting.
    Material empty = with_channel_records(m, plan);
    for (auto& s : empty.channels) {
        s.membership.assign(P, 0);
        s.counts.assign(P, 0);
    }

    uint32_t tau_max = 0;
    // The pool and the allocation's copies (engine/budget.hpp): 16 bytes a candidate, with
    // `caps` candidates per patch summed over the channels; held in memory up to 8 GiB.
    constexpr uint64_t kPoolLimitBytes = uint64_t(8) << 30;
    auto pool_bytes_for = [&](uint64_t caps) { return uint64_t(P) * caps * 16; };
    CompressReport r;
    if (budgeted) {
        const uint64_t empty_bytes = write_material_memory(empty, search).size();
        if (empty_bytes > budget) {
            uint64_t dict = 0;
            for (const auto& cp : plan) dict += 2 * cp.ensemble.element_count();
            throw ParamError(prm.budget_latents ? "budget_latents" : "budget_bytes",
                             "budget of " + std::to_string(budget) + " bytes (" +
                                 json::num(double(budget) / (2.0 * texels)) + " latents per texel) is smaller than the " +
                                 std::to_string(empty_bytes) + " bytes this file takes with no coefficients at all" +
                                 (prm.link_ensemble
                                      ? std::string(" (metadata, normalisation, per-patch membership and counts)")
                                      : " (dictionaries " + std::to_string(dict) +
                                            " bytes in fp16 before zstd, metadata, normalisation, per-patch "
                                            "membership and counts)") +
                                 "; raise the budget" +
                                 (prm.link_ensemble ? "" : ", use fewer {dicts} or {link_ensemble}") +
                                 // Spec 6.12: the f16 table is about a third of NORM after zstd.
                                 (pre.normalize && !norm_half ? ", or store the normalisation as f16 ({norm_table} f16)" : ""));
        }
        // The formula's 5 bytes a coefficient. With quantised values (spec 6.10) a coefficient is
        // stored in about 1.5 bytes instead of 2.5, and 6x the formula mean capped Y in every patch
        // (leather at 32 latents, d = 7: 29.03 dB at tau_max 1976, 29.49 at 4000): twice the candidates.
        const double per_coefficient = drop_bits ? 2.5 : 5.0;
        const double mean = double(budget - empty_bytes) / (per_coefficient * double(P) * double(plan.size()));
        tau_max = prm.budget_tau_max ? prm.budget_tau_max
                                     : uint32_t(std::max(16.0, std::min(double(kTauMax), std::ceil(6.0 * mean))));
        uint64_t core = 0;  // the largest channel core: N, or m1 m2 r (joint); each channel is capped at its own
        for (const auto& cp : plan) core = std::max(core, cp.ensemble.core_size());
        tau_max = uint32_t(std::min<uint64_t>(tau_max, core));
        const uint64_t pool_bytes = pool_bytes_for(uint64_t(plan.size()) * tau_max);
        if (pool_bytes > kPoolLimitBytes)
            throw ParamError("budget_tau_max", src.describe() + ": " + std::to_string(P) + " patches x " +
                                                   std::to_string(plan.size()) + " channels x tau_max " +
                                                   std::to_string(tau_max) + " candidates need up to " +
                                                   std::to_string(pool_bytes >> 20) +
                                                   " MiB, beyond the 8 GiB in-memory limit; lower {budget_tau_max} "
                                                   "or the budget");
        for (auto& cp : plan) cp.params.tau = uint32_t(std::min<uint64_t>(tau_max, cp.ensemble.core_size()));
        m.settings = empty.settings = settings_json(tau_max);
        for (size_t c = 0; c < empty.channels.size(); ++c) empty.channels[c].tau = plan[c].params.tau;
    }

    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        stream.read(first, count, out[0], out[1], out[2]);
    };
    std::vector<engine::ChannelQuality> quality;
    uint64_t file_bytes = 0;
    engine::BudgetFit fit;
    std::vector<uint64_t> coefficients(plan.size(), 0);
    std::vector<uint32_t> channel_tau(plan.size(), 0);
    uint32_t encodings = 0;
    if (budgeted) {
        engine::BudgetParams bp;
        bp.budget_bytes = budget;
        bp.weight = weights;
        bp.patch_weight = patch_weights;
        bp.border = prm.budget_border;
        bp.write = search;
        bp.final_zstd_level = prm.zstd_level;
        std::vector<uint32_t> slots;
        for (const auto& cp : plan) slots.push_back(cp.slot);
        // The derived cap is a guess (bytes a coefficient, and how the budget splits over channels).
        // Where it binds in an eighth of a channel's patches or more (their lists are kept whole),
        // that channel's cap doubles, up to its core, and the patches are encoded again: at most
        // kCapDoublings times, never with an explicit {budget_tau_max}. Leather at 32 latents, a
        // joint ratio-chroma ensemble: every Y list was whole at the derived 5052, and 12800 gave
        // +0.45 dB (README, "Quality per byte").
        constexpr uint32_t kCapDoublings = 2;
        for (;;) {
            m.channels = engine::compress_patches(make, P, shape, reader, plan, batch, hooks.progress, &quality);
            ++encodings;
            // Spec 6.10: the allocation sees the values a reader decodes, and only the coefficients the
            // codes can hold (the file's writer would drop the rest, so the search could not fill the budget).
            if (drop_bits) m = quantise_values(m, drop_bits);
            note("allocating candidates to " + std::to_string(budget) + " bytes...");
            fit = engine::fit_budget(m, slots, bp);
            if (prm.budget_tau_max || encodings > kCapDoublings) break;
            std::vector<uint32_t> grown(plan.size());
            uint64_t candidates_cap = 0;
            bool grow = false;
            for (size_t c = 0; c < plan.size(); ++c) {
                const uint64_t core = plan[c].ensemble.core_size(), tau = plan[c].params.tau;
                grown[c] = uint32_t(tau);
                if (fit.whole_lists_per_channel[c] * 8 >= P && tau < core) {
                    grown[c] = uint32_t(std::min<uint64_t>({2 * tau, core, kTauMax}));
                    grow = grow || grown[c] > tau;
                }
                candidates_cap += grown[c];
            }
            if (!grow || pool_bytes_for(candidates_cap) > kPoolLimitBytes) break;
            std::string caps;
            for (size_t c = 0; c < plan.size(); ++c) {
                plan[c].params.tau = grown[c];
                empty.channels[c].tau = grown[c];
                tau_max = std::max(tau_max, grown[c]);
                caps += std::string(c ? ", " : "") + plan[c].name + " " + std::to_string(grown[c]);
            }
            m.settings = empty.settings = settings_json(tau_max);
            note("candidates kept whole in many patches: encoding again with caps " + caps + "...");
        }
        const std::string ens_dir =
            prm.link_ensemble ? std::filesystem::absolute(prm.ensemble).parent_path().string() : std::string();
        if (prm.border_refit > 0 || prm.border_refit_auto) {
            // Issue 14: the kept values refitted with the border weighted (one more pass over the
            // patches), then the budget fitted again: the values' stored bytes change a little.
            // border_refit_auto: every weight choose_border_refit may try (its ladder and the
            // midpoints below each step) refitted in the same pass, each fitted to the budget when tried.
            const std::vector<double> weights = prm.border_refit_auto
                                                    ? std::vector<double>{1, 2, 4, 8, 16, 0.5, 1.5, 3, 6, 12}
                                                    : std::vector<double>{prm.border_refit};
            note(weights.size() == 1 ? "refitting the kept values with border weight " + json::num(weights[0]) + "..."
                                     : "refitting the kept values with border weights 0.5 to 16 (" +
                                           std::to_string(weights.size()) + " weights, one pass)...");
            std::vector<Material> refits =
                engine::refit_border(make, fit.material, slots, reader, batch, weights, drop_bits);
            auto fit_at = [&](double B) {
                const size_t i = size_t(std::find(weights.begin(), weights.end(), B) - weights.begin());
                if (i == weights.size()) throw std::logic_error("border refit: weight not refitted");
                refit_b = B;
                Material w = std::move(refits[i]);
                w.settings = settings_json(tau_max);
                return engine::fit_budget(w, slots, bp);
            };
            if (!prm.border_refit_auto) {
                fit = fit_at(prm.border_refit);
            } else {
                r.seam_target = prm.seam_target;
                const engine::BudgetFit plain = std::move(fit);
                refit_b = choose_border_refit(src, plain, fit_at, ens_dir, prm, fit, r.refit_trials, note);
            }
        }
        r.border_refit = refit_b;
        m = std::move(fit.material);
        // The error of what a reader decodes: fp16 values and dictionaries, texels inside the image.
        note("measuring the decoded error...");
        const Material back = read_material_memory(fit.bytes.data(), fit.bytes.size(), {}, ens_dir);
        quality = engine::decoded_quality(make, back, slots, reader, batch);
        file_bytes = fit.bytes.size();
        write_file_atomic(out_path, fit.bytes);
        for (size_t c = 0; c < m.channels.size(); ++c) {
            coefficients[c] = m.channels[c].locations.size();
            channel_tau[c] = m.channels[c].tau;
        }
    } else {
        // Tile rows are contiguous runs of patches: encode them in order and hand every completed
        // tile to the streaming writer, so only a batch and one row of tiles are in memory.
        TileStreamer streamer(out_path, m, plan, wo);
        engine::PatchSink sink = [&](uint32_t first, uint32_t n, std::vector<SparseChannel>& coded) {
            for (size_t c = 0; c < coded.size(); ++c) coefficients[c] += coded[c].locations.size();
            streamer.add(first, n, coded);
        };
        const auto records = engine::compress_patches(make, P, shape, reader, plan, batch, hooks.progress, &quality, sink);
        file_bytes = streamer.finish();
        for (size_t c = 0; c < records.size(); ++c) channel_tau[c] = records[c].tau;
        r.streamed = true;
    }

    // The other way of counting the dictionaries: a material that names a shared ensemble file, or
    // one that embeds them. Only the dictionary chunks differ, so the empty material written both
    // ways gives the difference exactly (payloads are padded to 64 bytes, the last one is a stream).
    uint64_t other_bytes = 0, ensemble_file_bytes = 0;
    {
        WriteOptions other = wo;
        ScratchFile scratch;
        if (prm.link_ensemble) {
            other.external_ensemble.clear();
        } else if (from_file) {
            other.external_ensemble = ens_path;
        } else {
            // Random dictionaries have no file yet: write them as one to count the material naming it.
            EnsembleSet es;
            for (const auto& c : empty.channels) es.channels.push_back(EnsembleChannel{c.name, c.tau, c.epsilon, c.ensemble});
            scratch.path = (std::filesystem::temp_directory_path() /
                            ("btfz_compress_ensemble." + std::to_string(::getpid()) + ".btfz"))
                               .string();
            write_ensemble(scratch.path, es);
            other.external_ensemble = scratch.path;
        }
        const int64_t delta = int64_t(write_material_memory(empty, other).size()) -
                              int64_t(write_material_memory(empty, wo).size());
        other_bytes = uint64_t(int64_t(file_bytes) + delta);
        ensemble_file_bytes = std::filesystem::file_size(prm.link_ensemble || from_file ? ens_path : scratch.path);
    }

    r.file = out_path;
    r.zstd_level = prm.zstd_level;
    r.source = src.describe();
    r.device = device;
    r.ensemble = from_file ? ens_path
                 : prm.joint_rank ? hosvd_text() : "random orthonormal, seed " + std::to_string(seed);
    r.width = m.width;
    r.height = m.height;
    r.patches = P;
    r.m1 = m1;
    r.m2 = m2;
    r.nL = shape.nL;
    r.nV = shape.nV;
    r.K = ensemble_K;
    r.bytes = file_bytes;
    r.dictionaries_embedded = !prm.link_ensemble;
    r.bytes_with_dictionaries = prm.link_ensemble ? other_bytes : file_bytes;
    r.bytes_without_dictionaries = prm.link_ensemble ? file_bytes : other_bytes;
    r.ensemble_file_bytes = ensemble_file_bytes;
    r.budgeted = budgeted;
    r.error_measured_on = budgeted ? "decoded file, texels inside the image" : "Algorithm 2, data points";
    if (budgeted) {
        r.budget_bytes = budget;
        r.budget_space = space;
        r.weights = weights;
        r.weights_per_patch = !patch_weights.empty();
        r.empty_file_bytes = fit.empty_bytes;
        r.candidates = fit.pool_coefficients;
        r.kept = fit.coefficients;
        r.tau_max = tau_max;
        r.files_measured = fit.files;
        r.lists_at_tau_max = uint32_t(fit.whole_lists);
        r.encodings = encodings;
        r.final_files = fit.final_files;
        r.search_kept = fit.search_coefficients;
        r.pool_exhausted = fit.pool_exhausted;
        r.threshold = fit.threshold;
    }
    double err_all = 0, energy_all = 0;
    for (size_t i = 0; i < plan.size(); ++i) {
        CompressReport::Channel c;
        c.name = plan[i].name;
        c.slot = plan[i].slot;
        c.tau = channel_tau[i];
        c.cap = budgeted ? plan[i].params.tau : 0;
        c.coefficients = coefficients[i];
        c.error = quality[i].mean_error;
        c.energy = quality[i].mean_energy;
        c.snr_db = snr(c.energy, c.error);
        c.reached = quality[i].reached;
        c.gram = plan[i].params.error_model == ErrorModel::Gram;
        err_all += c.error;
        energy_all += c.energy;
        r.weighted_error += weights[c.slot] * c.error;
        r.channels.push_back(c);
    }
    r.snr_db = snr(energy_all, err_all);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

}  // namespace btfz::pipeline
