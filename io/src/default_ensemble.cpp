// Lookup of the shipped default ensembles (default_ensemble.hpp).
#include "btfz/io/default_ensemble.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "json.hpp"

namespace btfz::io {

std::vector<std::string> data_dirs() {
    std::vector<std::string> d;
    if (const char* env = std::getenv("BTFZ_DATA_DIR"))
        if (*env) d.push_back(env);
#ifdef BTFZ_INSTALL_DATA_DIR
    d.push_back(BTFZ_INSTALL_DATA_DIR);
#endif
#ifdef BTFZ_SOURCE_DATA_DIR
    d.push_back(BTFZ_SOURCE_DATA_DIR);
#endif
    return d;
}

std::vector<DefaultEnsemble> default_ensembles() {
    std::vector<DefaultEnsemble> out;
    for (const auto& dir : data_dirs()) {
        std::ifstream f(dir + "/ensembles/index.txt");
        std::string line;
        while (std::getline(f, line)) {
            if (line.empty() || line[0] == '#') continue;
            std::istringstream in(line);
            DefaultEnsemble e;
            std::string file;
            int log = 0, yuv = 0, norm = 0;
            if (!(in >> file >> e.shape.m1 >> e.shape.m2 >> e.shape.nL >> e.shape.nV >> log >> yuv >> norm)) continue;
            std::getline(in, e.description);
            const size_t first = e.description.find_first_not_of(' ');
            e.description = first == std::string::npos ? "" : e.description.substr(first);
            e.pre.log = log != 0;
            e.pre.yuv = yuv != 0;
            e.pre.normalize = norm != 0;
            e.path = dir + "/ensembles/" + file;
            if (std::ifstream(e.path).good()) out.push_back(e);
        }
    }
    return out;
}

std::optional<PreprocessOptions> ensemble_preprocess(const std::string& training_json) {
    json::Value v;
    try {
        v = json::parse(training_json, "training metadata");
    } catch (const std::exception&) {
        return std::nullopt;  // not JSON: records nothing
    }
    const json::Value* p = v.find("parameters");
    const json::Value* log = p ? p->find("log") : nullptr;
    if (!log || log->type != json::Value::Number) return std::nullopt;
    auto flag = [&](const char* key, bool def) {
        const json::Value* f = p->find(key);
        return f && f->type == json::Value::Number ? f->num != 0 : def;
    };
    PreprocessOptions o;
    o.log = log->num != 0;
    o.yuv = flag("yuv", true);
    o.normalize = flag("normalize", true);
    o.ratio_chroma = flag("ratio_chroma", false);
    return o;
}

std::optional<DefaultEnsemble> find_default_ensemble(const Shape& s) {
    for (const auto& e : default_ensembles())
        if (e.shape == s) return e;
    return std::nullopt;
}

}  // namespace btfz::io
