// compare: a .btfz against its source, beside the PCA baseline (pipeline.hpp, engine/compare.hpp).
#include <cmath>
#include <filesystem>
#include <sstream>

#include "btfz/io/source.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/reader.hpp"

namespace btfz::pipeline {

namespace {

std::string figures_json(const engine::QualityFigures& f, const std::string& in) {
    using json::num;
    std::ostringstream o;
    o << in << "\"psnr_rgb\": " << num(f.psnr_rgb) << ",\n"
      << in << "\"psnr_log\": " << num(f.psnr_log) << ",\n"
      << in << "\"mre\": " << num(f.mre) << ",\n"
      << in << "\"mse\": " << num(f.mse) << ",\n"
      << in << "\"snr\": {\"R\": " << num(f.snr[0]) << ", \"G\": " << num(f.snr[1]) << ", \"B\": " << num(f.snr[2]) << "},\n"
      << in << "\"bytes\": " << f.bytes << ",\n"
      << in << "\"bytes_per_texel\": " << num(f.bytes_per_texel) << ",\n"
      << in << "\"latents_per_texel\": " << num(f.latents_per_texel) << ",\n"
      << in << "\"seam_score\": " << num(f.seam_score) << ",\n"
      << in << "\"seam_decoded\": " << num(f.seam_decoded) << ",\n"
      << in << "\"seam_source\": " << num(f.seam_source) << ",\n"
      << in << "\"colour_error\": " << num(f.colour_error) << ",\n"
      << in << "\"colour_error_worst\": {\"value\": " << num(f.colour_error_worst) << ", \"light\": " << f.worst_light
      << ", \"view\": " << f.worst_view << "},\n"
      << in << "\"colour_error_weighted\": " << num(f.colour_error_weighted) << ",\n"
      << in << "\"delta_e00\": " << num(f.delta_e00) << ",\n"
      << in << "\"delta_e00_chroma\": " << num(f.delta_e00_chroma) << ",\n"
      << in << "\"delta_e00_worst\": {\"value\": " << num(f.delta_e00_worst) << ", \"light\": " << f.de_worst_light
      << ", \"view\": " << f.de_worst_view << "},\n"
      << in << "\"nonfinite\": " << f.nonfinite << ",\n"
      << in << "\"seconds\": " << num(f.seconds);
    return o.str();
}

std::string ranks(const engine::PcaCandidate& c) {
    return "[" + std::to_string(c.ranks[0]) + ", " + std::to_string(c.ranks[1]) + ", " + std::to_string(c.ranks[2]) + "]";
}

}  // namespace

void CompareParams::validate() const {
    const bool extra = !engine.baseline_sweep.empty() || !baseline_latents.empty();
    if (extra && !engine.baseline) throw ParamError("baseline_sweep", "more baseline budgets need {baseline} pca");
    for (double v : baseline_latents)
        if (!(v > 0) || !std::isfinite(v) || v > 1e15)
            throw ParamError("baseline_latents", "{baseline_latents}: expected positive numbers");
    if (engine.baseline && engine.pca.transforms.empty())
        throw ParamError("pca_transform", "{pca_transform}: no transform given");
    if (engine.threads > 256) throw ParamError("threads", "{threads}: expected 1 to 256 (0: all cores)");
}

namespace {

// The material file first: its size (and dictionaries when external) is the byte count.
Material read_counted(const std::string& file, CompareReport& r) {
    std::error_code ec;
    r.file_bytes = std::filesystem::file_size(file, ec);
    if (ec) throw IoError(file + ": " + ec.message());
    Material m = read_material(file);
    if (Reader::open_file(file)->has_external_ensemble())
        for (const auto& c : m.channels) r.external_dictionary_bytes += 2 * c.ensemble.element_count();
    return m;
}

void run(io::Source& src, const Material& m, const CompareParams& params, const Note& note, CompareReport& r) {
    r.source = src.describe();
    engine::CompareParams p = params.engine;
    p.bytes = r.file_bytes + r.external_dictionary_bytes;
    if (note) p.log = note;
    // A latent is one fp16 value per texel: 2 bytes x texels.
    for (double l : params.baseline_latents)
        p.baseline_sweep.push_back(uint64_t(std::llround(l * 2.0 * double(src.width()) * double(src.height()))));
    r.result = engine::compare(src, m, p);
}

}  // namespace

CompareReport compare(const std::string& source, const std::string& file, const CompareParams& params,
                      const Note& note) {
    params.validate();
    CompareReport r;
    r.file = file;
    r.seed = params.engine.seed;
    const Material m = read_counted(file, r);
    if (source.rfind("synth:", 0) != 0 && !std::filesystem::exists(source))
        throw IoError(source + ": no such file or folder");
    auto src = io::open_source(source);
    run(*src, m, params, note, r);
    return r;
}

CompareReport compare(io::Source& source, const std::string& file, const CompareParams& params, const Note& note) {
    params.validate();
    CompareReport r;
    r.file = file;
    r.seed = params.engine.seed;
    const Material m = read_counted(file, r);
    run(source, m, params, note, r);
    return r;
}

std::string CompareReport::json() const {
    using json::num;
    const auto& res = result;
    std::ostringstream o;
    o << "{\n  \"source\": " << json::str(source) << ",\n  \"file\": " << json::str(file) << ",\n  \"width\": " << res.width
      << ",\n  \"height\": " << res.height << ",\n  \"lights\": " << res.nL << ",\n  \"views\": " << res.nV
      << ",\n  \"pairs\": " << res.pairs.size() << ",\n  \"seed\": " << seed << ",\n  \"peak\": " << num(res.peak)
      << ",\n  \"file_bytes\": " << file_bytes << ",\n  \"external_dictionary_bytes\": " << external_dictionary_bytes
      << ",\n"
      << figures_json(res.btfz, "  ");
    if (res.has_baseline) {
        const auto& b = res.baseline_model;
        o << ",\n  \"baseline\": {\n    \"method\": \"pca\",\n    \"transform\": \"" << engine::pca_transform_name(b.transform)
          << "\",\n    \"allocation\": \"" << engine::pca_allocation_name(b.allocation) << "\",\n    \"ranks\": "
          << ranks(b) << ",\n"
          << figures_json(res.baseline, "    ") << ",\n    \"candidates\": [";
        for (size_t i = 0; i < res.candidates.size(); ++i) {
            const auto& c = res.candidates[i];
            o << (i ? ",\n      " : "\n      ") << "{\"transform\": \"" << engine::pca_transform_name(c.transform)
              << "\", \"allocation\": \"" << engine::pca_allocation_name(c.allocation) << "\", \"ranks\": " << ranks(c)
              << ", \"bytes\": " << c.bytes << ", \"psnr_rgb\": " << num(c.psnr_rgb) << "}";
        }
        o << "\n    ],\n    \"total_seconds\": " << num(res.pca_seconds) << "\n  }";
    }
    if (!res.sweep.empty()) {
        o << ",\n  \"baseline_sweep\": [";
        for (size_t i = 0; i < res.sweep.size(); ++i) {
            const auto& sp = res.sweep[i];
            o << (i ? ",\n    {\n" : "\n    {\n") << "      \"budget\": " << sp.budget << ",\n      \"transform\": \""
              << engine::pca_transform_name(sp.model.transform) << "\",\n      \"allocation\": \""
              << engine::pca_allocation_name(sp.model.allocation) << "\",\n      \"ranks\": " << ranks(sp.model) << ",\n"
              << figures_json(sp.figures, "      ") << "\n    }";
        }
        o << "\n  ]";
    }
    o << "\n}\n";
    return o.str();
}

}  // namespace btfz::pipeline
