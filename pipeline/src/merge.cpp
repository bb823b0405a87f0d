// btfz merge-ensembles: one ensemble from several (pipeline.hpp, merge_ensembles). An ensemble is a
// set of dictionaries (SparseBTF Algorithm 2 picks one per data point), so dictionaries trained on
// different sets, e.g. one ensemble per class of material, can serve one database together.
#include <algorithm>
#include <sstream>

#include "btfz/format.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/pipeline.hpp"

namespace btfz::pipeline {

namespace {

std::string pre_text(const std::optional<io::PreprocessOptions>& p) {
    if (!p) return "no recorded pre-processing";
    return std::string(p->log ? "log" : "linear") + (p->yuv ? (p->ratio_chroma ? ", ratio chroma" : ", YUV") : ", RGB") +
           (p->normalize ? ", normalised" : ", not normalised");
}

bool same_pre(const std::optional<io::PreprocessOptions>& a, const std::optional<io::PreprocessOptions>& b) {
    if (!a || !b) return !a && !b;
    return a->log == b->log && a->yuv == b->yuv && a->normalize == b->normalize && a->ratio_chroma == b->ratio_chroma;
}

}  // namespace

EnsembleSet merge_ensembles(const std::vector<EnsembleSet>& parts, const std::vector<std::string>& names) {
    if (parts.size() < 2) throw ParamError("inputs", "{inputs}: merging needs at least two ensembles");
    auto name = [&](size_t i) { return i < names.size() ? names[i] : "ensemble " + std::to_string(i + 1); };
    const EnsembleSet& first = parts[0];
    if (first.channels.empty()) throw ParamError("inputs", "{inputs}: " + name(0) + " has no channels");
    const auto pre0 = io::ensemble_preprocess(first.training_json);
    uint64_t K = 0;
    for (size_t i = 0; i < parts.size(); ++i) {
        const EnsembleSet& e = parts[i];
        const std::string what = name(i) + " against " + name(0) + ": ";
        if (e.channels.size() != first.channels.size())
            throw ParamError("inputs", "{inputs}: " + what + std::to_string(e.channels.size()) + " channels, not " +
                                           std::to_string(first.channels.size()));
        for (size_t c = 0; c < e.channels.size(); ++c) {
            const Ensemble& a = e.channels[c].ensemble;
            const Ensemble& b = first.channels[c].ensemble;
            const std::string ch = std::string("channel ") + e.channels[c].name + ": ";
            if (e.channels[c].name != first.channels[c].name)
                throw ParamError("inputs", "{inputs}: " + what + "channel " + std::to_string(c) + " is " +
                                               e.channels[c].name + ", not " + first.channels[c].name);
            if (a.shape != b.shape)
                throw ParamError("inputs", "{inputs}: " + what + ch + "dictionaries of " + std::to_string(a.shape.m1) +
                                               " x " + std::to_string(a.shape.m2) + " x " + std::to_string(a.shape.nL) +
                                               " x " + std::to_string(a.shape.nV) + ", not " + std::to_string(b.shape.m1) +
                                               " x " + std::to_string(b.shape.m2) + " x " + std::to_string(b.shape.nL) +
                                               " x " + std::to_string(b.shape.nV));
            if (a.joint_rank != b.joint_rank)
                throw ParamError("inputs", "{inputs}: " + what + ch + "joint rank " + std::to_string(a.joint_rank) +
                                               ", not " + std::to_string(b.joint_rank) + " (0: separable)");
        }
        const auto pre = io::ensemble_preprocess(e.training_json);
        if (!same_pre(pre, pre0))
            throw ParamError("inputs", "{inputs}: " + what + "trained in another working space (" + pre_text(pre) +
                                           ", not " + pre_text(pre0) + ")");
        K += e.channels[0].ensemble.K;
    }
    if (K > 256)
        throw ParamError("inputs", "{inputs}: " + std::to_string(K) +
                                       " dictionaries in all, at most 256 (membership is one byte)");
    EnsembleSet out = first;
    for (size_t c = 0; c < out.channels.size(); ++c) {
        Ensemble& m = out.channels[c].ensemble;
        m.K = uint32_t(K);
        for (size_t i = 1; i < parts.size(); ++i) {
            const Ensemble& e = parts[i].channels[c].ensemble;
            for (int j = 0; j < 4; ++j) m.mode[j].insert(m.mode[j].end(), e.mode[j].begin(), e.mode[j].end());
        }
    }
    // The working space where compress reads it (io::ensemble_preprocess), and each part verbatim.
    std::ostringstream o;
    o << "{\"writer\":\"btfz merge-ensembles\",\"parameters\":{";
    if (pre0)
        o << "\"log\":" << int(pre0->log) << ",\"yuv\":" << int(pre0->yuv) << ",\"normalize\":" << int(pre0->normalize)
          << ",\"ratio_chroma\":" << int(pre0->ratio_chroma);
    o << "},\"K\":" << K << ",\"parts\":[";
    uint32_t k0 = 0;
    for (size_t i = 0; i < parts.size(); ++i) {
        const uint32_t k = parts[i].channels[0].ensemble.K;
        o << (i ? "," : "") << "{\"name\":" << json::str(name(i)) << ",\"K\":" << k << ",\"first_dictionary\":" << k0
          << ",\"training_json\":" << json::str(parts[i].training_json) << "}";
        k0 += k;
    }
    o << "]}";
    out.training_json = o.str();
    return out;
}

MergeReport merge_ensembles(const std::vector<std::string>& inputs, const std::string& out) {
    if (out.empty()) throw ParamError("out", "{out}: no output file given");
    std::vector<EnsembleSet> parts;
    for (const std::string& path : inputs) parts.push_back(read_ensemble(path));
    const EnsembleSet merged = merge_ensembles(parts, inputs);
    write_ensemble(out, merged);
    MergeReport r;
    r.K = merged.channels[0].ensemble.K;
    for (const auto& p : parts) r.parts.push_back(p.channels[0].ensemble.K);
    r.channels = uint32_t(merged.channels.size());
    return r;
}

}  // namespace btfz::pipeline
