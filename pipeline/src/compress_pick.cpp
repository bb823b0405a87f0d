// compress_pick: the candidate ensembles at one budget, the best decoded file kept
// (pipeline/compress_pick.hpp).
#include "btfz/pipeline/compress_pick.hpp"

#include <algorithm>
#include <exception>
#include <filesystem>
#include <optional>
#include <sstream>

#include "btfz/format.hpp"
#include "btfz/reader.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/params.hpp"

namespace btfz::pipeline {

namespace fs = std::filesystem;

void PickParams::validate(const CompressParams& base) const {
    if (ensembles.size() < 2 && !chroma && !normalize)
        throw ParamError("ensemble", "{ensemble}: picking needs two or more ensemble files");
    bool own = false;
    for (const auto& e : ensembles) {
        if (e == kOwnDictionaries) {
            own = true;
            continue;
        }
        if (e.empty() || !fs::is_regular_file(e)) throw ParamError("ensemble", "{ensemble} " + e + ": no such file");
    }
    if (own && !base.joint_rank)
        throw ParamError("ensemble", std::string("{ensemble} '") + kOwnDictionaries +
                                         "' is the material's own dictionaries: give their ranks with {joint_rank}");
    if (own && base.link_ensemble)
        throw ParamError("link_ensemble", std::string("{link_ensemble} with '") + kOwnDictionaries +
                                              "': the own dictionaries are embedded, so every candidate must embed "
                                              "its dictionaries to count the same bytes");
    if (!base.budgeted())
        throw ParamError(chroma ? "ratio_chroma" : normalize ? "normalize" : "ensemble",
                         std::string(chroma || normalize ? "choosing the working space" : "{ensemble} with several files") +
                             " needs {budget_latents} or {budget_bytes}, so the candidates are compared at equal bytes");
    if (pairs == 0) throw ParamError("pairs", "{pairs} must be at least 1");
}

std::string PickReport::json() const {
    std::ostringstream o;
    o << "{\n  \"picked\": " << picked << ",\n  \"candidates\": [";
    for (size_t i = 0; i < candidates.size(); ++i) {
        const Candidate& c = candidates[i];
        o << (i ? "," : "") << "\n    {\"ensemble\": " << json::str(c.ensemble)
          << ", \"ratio_chroma\": " << (c.ratio_chroma ? "true" : "false")
          << ", \"normalize\": " << (c.normalized ? "true" : "false") << ", \"joint_rank\": " << c.joint_rank
          << ", \"bytes\": " << c.bytes << ", \"psnr_rgb\": " << json::num(c.psnr_rgb)
          << ", \"error\": " << json::str(c.error) << "}";
    }
    o << "\n  ],\n  \"report\": " << report.json() << "}\n";
    return o.str();
}

PickReport compress_pick(const std::string& source, const std::string& out, const CompressParams& base,
                         const PickParams& pick, const CompressHooks& hooks) {
    pick.validate(base);
    // Candidates: each ensemble (or the base's own dictionaries), in one or both chroma spaces,
    // with the per-pair normalisation as the base has it or both ways.
    // An ensemble file fixes the normalisation it was trained with (compress refuses another), so
    // only the material's own dictionaries (or a base without an ensemble) are tried both ways.
    struct Cand {
        std::string ensemble;
        bool ratio;
        std::optional<bool> normalize;
    };
    std::vector<Cand> cands;
    const std::vector<std::string> ens = pick.ensembles.empty() ? std::vector<std::string>{base.ensemble} : pick.ensembles;
    const std::vector<bool> ratios = pick.chroma ? std::vector<bool>{false, true}
                                                 : std::vector<bool>{base.ratio_chroma.value_or(false)};
    // A candidate's parameters: an ensemble file without the HOSVD ranks, or the own dictionaries.
    auto params_for = [&](const Cand& c) {
        const std::string& e = c.ensemble;
        CompressParams p = base;
        p.ratio_chroma = c.ratio;
        p.normalize = c.normalize;
        if (e == kOwnDictionaries) {
            p.ensemble.clear();
        } else {
            p.ensemble = e;
            if (!pick.ensembles.empty()) p.joint_rank.reset();
        }
        return p;
    };
    for (const auto& e : ens) {
        const bool own = params_for({e, false, std::nullopt}).own_dictionaries();
        const std::vector<std::optional<bool>> norms =
            pick.normalize && own ? std::vector<std::optional<bool>>{true, false}
                                  : std::vector<std::optional<bool>>{pick.normalize ? std::nullopt : base.normalize};
        for (bool ratio : ratios)
            for (const auto& norm : norms) cands.push_back({e, ratio, norm});
    }
    for (const auto& c : cands) params_for(c).validate();
    PickReport r;
    std::vector<std::string> temps;
    std::vector<CompressReport> reports;
    std::exception_ptr first;
    auto cleanup = [&] {
        std::error_code ec;
        for (const auto& t : temps) fs::remove(t, ec);
    };
    try {
        for (size_t i = 0; i < cands.size(); ++i) {
            PickReport::Candidate c;
            const CompressParams p = params_for(cands[i]);
            c.ensemble = p.ensemble;  // empty: the own dictionaries
            c.ratio_chroma = cands[i].ratio;
            // Beside `out`, so a linked file resolves its ensemble from the same folder (spec 7.4).
            const std::string tmp = out + ".pick" + std::to_string(i) + ".tmp";
            try {
                temps.push_back(tmp);
                reports.push_back(compress(source, tmp, p, hooks));
                c.bytes = reports.back().bytes;
                CompareParams cp;
                cp.engine.pairs = pick.pairs;
                const CompareReport cr = compare(source, tmp, cp);
                c.psnr_rgb = cr.result.btfz.psnr_rgb;
                const Material m = Reader::open_file(tmp)->material();
                for (const auto& ch : m.channels)  // META's joint_rank
                    c.joint_rank = std::max(c.joint_rank, ch.ensemble.joint_rank);
                c.normalized = m.pre.normalize;
            } catch (const ParamError&) {
                throw;  // the same for every candidate: the user's parameters
            } catch (const std::exception& e) {
                if (!first) first = std::current_exception();
                c.error = e.what();
                if (reports.size() < temps.size()) reports.emplace_back();
                if (hooks.note) hooks.note("candidate " + c.ensemble + ": " + c.error);
            }
            if (hooks.note && c.error.empty())
                hooks.note("candidate " + (c.ensemble.empty() ? std::string("(own dictionaries)") : c.ensemble) +
                           (c.ratio_chroma ? ", ratio chroma" : "") + (c.normalized ? "" : ", not normalised") + (c.joint_rank ? " (joint, rank " + std::to_string(c.joint_rank) + ")" : " (separable)") +
                           ": " + std::to_string(c.bytes) + " bytes, " + json::num(c.psnr_rgb) + " dB");
            r.candidates.push_back(c);
        }
        bool any = false;
        for (size_t i = 0; i < r.candidates.size(); ++i) {
            if (!r.candidates[i].error.empty()) continue;
            if (!any || r.candidates[i].psnr_rgb > r.candidates[r.picked].psnr_rgb) r.picked = i;
            any = true;
        }
        if (!any) std::rethrow_exception(first);
        fs::rename(temps[r.picked], out);
        r.report = reports[r.picked];
        r.report.file = out;
    } catch (...) {
        cleanup();
        throw;
    }
    cleanup();
    return r;
}

}  // namespace btfz::pipeline
