// SparseBTF release -> Material: finds the per-channel files, checks that their shapes agree, and
// reorders coefficients within each patch into the model's order.
#include "btfz/io/sparsebtf_import.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <stdexcept>

#include "btfz/half.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "json.hpp"

namespace btfz::io {
namespace fs = std::filesystem;

namespace {
constexpr uint32_t kK = 8, kPatches = 1600, kPatchesX = 40, kPatch = 10;

// Coeffs_BTF_<material>_<eps>_<C>.bin; returns the path and the epsilon text, or "" when absent.
std::pair<std::string, std::string> find_coefficients(const std::string& dir, const std::string& material, char c) {
    const std::string prefix = "Coeffs_BTF_" + material + "_", suffix = std::string("_") + c + ".bin";
    std::pair<std::string, std::string> found;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        if (n.size() <= prefix.size() + suffix.size() || n.compare(0, prefix.size(), prefix) != 0 ||
            n.compare(n.size() - suffix.size(), suffix.size(), suffix) != 0)
            continue;
        if (!found.first.empty())
            throw std::runtime_error(dir + ": more than one coefficient file for channel " + std::string(1, c) + " (" +
                                     fs::path(found.first).filename().string() + ", " + n + ")");
        found = {e.path().string(), n.substr(prefix.size(), n.size() - prefix.size() - suffix.size())};
    }
    if (ec) throw std::runtime_error(dir + ": cannot list the folder (" + ec.message() + ")");
    return found;
}
}  // namespace

SparseBtfImport import_sparsebtf_release(const std::string& dict_dir, const std::string& coeff_dir,
                                         const std::string& name, const std::string& angles_file) {
    std::error_code ec;
    if (!fs::is_directory(coeff_dir, ec)) throw std::runtime_error(coeff_dir + ": not a folder (the coefficients folder)");
    if (!fs::is_directory(dict_dir, ec)) throw std::runtime_error(dict_dir + ": not a folder (the dictionaries folder)");
    if (name.empty() || name.find('/') != std::string::npos) throw std::runtime_error("material '" + name + "' is not a material name");

    SparseBtfImport out;
    Material& m = out.material;
    const std::vector<Direction> dirs = read_release_angles(angles_file);
    m.lights = m.views = dirs;
    m.width = m.height = kPatchesX * kPatch;
    m.m1 = m.m2 = kPatch;
    m.K = kK;
    const Shape shape = m.shape();

    std::string settings = "{\"source\": \"SparseBTF reference release\", \"material\": " + json::quote(name) +
                           ", \"channels\": {";
    bool first_channel = true;
    for (char c : {'Y', 'U', 'V'}) {
        const auto [path, eps_text] = find_coefficients(coeff_dir, name, c);
        if (path.empty()) {
            out.absent.push_back(c);
            out.notes.push_back(std::string("channel ") + c + ": no Coeffs_BTF_" + name + "_*_" + c + ".bin in " +
                                coeff_dir + "; the channel is absent from the output");
            continue;
        }
        const ReleaseCoefficients rc = read_release_coefficients(path, kK, kPatches);
        if (rc.shape != shape)
            throw std::runtime_error(path + ": dims " + std::to_string(rc.shape.m1) + "x" + std::to_string(rc.shape.m2) + "x" +
                                     std::to_string(rc.shape.nL) + "x" + std::to_string(rc.shape.nV) + " do not match 10x10 patches over the " +
                                     std::to_string(dirs.size()) + " directions of " + angles_file);
        const std::string dict_path = (fs::path(dict_dir) / (std::string("DictEnsOrth4D") + c + ".bin")).string();
        Ensemble ens = read_release_dictionaries(dict_path, kK);
        if (ens.shape != shape) throw std::runtime_error(dict_path + ": dictionary shape does not match the coefficients of " + path);

        SparseChannel ch;
        ch.name = c;
        char* end = nullptr;
        const double eps = std::strtod(eps_text.c_str(), &end);
        if (end == eps_text.c_str() || *end != '\0' || !(eps > 0))
            throw std::runtime_error(path + ": cannot read the error threshold from the file name ('" + eps_text + "')");
        ch.epsilon = float(eps);
        ch.error_model = ErrorModel::Energy;
        ch.encoded_with_fp16 = false;
        ch.ensemble = std::move(ens);
        ch.membership = rc.membership;
        ch.counts = rc.counts;
        ch.tau = rc.counts.empty() ? 0 : *std::max_element(rc.counts.begin(), rc.counts.end());
        ch.locations.resize(rc.locations.size());
        ch.values.resize(rc.values.size());
        // Model order within a patch: decreasing |value|, ties by lower location.
        uint64_t first = 0;
        std::vector<uint32_t> order;
        for (uint32_t p = 0; p < kPatches; ++p) {
            const uint32_t n = rc.counts[p];
            order.resize(n);
            std::iota(order.begin(), order.end(), 0u);
            std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
                const float va = std::abs(half_to_float(rc.values[first + a])), vb = std::abs(half_to_float(rc.values[first + b]));
                return va != vb ? va > vb : rc.locations[first + a] < rc.locations[first + b];
            });
            for (uint32_t i = 0; i < n; ++i) {
                ch.locations[first + i] = rc.locations[first + order[i]];
                ch.values[first + i] = rc.values[first + order[i]];
            }
            for (uint32_t i = 1; i < n; ++i)
                if (ch.locations[first + i] == ch.locations[first + i - 1])
                    throw std::runtime_error(path + ": patch " + std::to_string(p) + " lists location " +
                                             std::to_string(ch.locations[first + i]) + " twice");
            first += n;
        }
        settings += std::string(first_channel ? "" : ", ") + "\"" + c + "\": {\"file\": " +
                    json::quote(fs::path(path).filename().string()) + ", \"coefficients\": " +
                    std::to_string(rc.locations.size()) + "}";
        first_channel = false;
        out.notes.push_back(std::string("channel ") + c + ": " + std::to_string(rc.locations.size()) + " coefficients, tau " +
                            std::to_string(ch.tau) + ", epsilon " + eps_text + " from " + fs::path(path).filename().string());
        m.channels.push_back(std::move(ch));
    }
    if (m.channels.empty())
        throw std::runtime_error(coeff_dir + ": no Coeffs_BTF_" + name + "_*_{Y,U,V}.bin files for material '" + name + "'");

    const std::string ms = (fs::path(coeff_dir) / (name + "_mean_std.bin")).string();
    m.pre = read_release_mean_std(ms, shape.nL, shape.nV);

    settings += "}, \"absent\": [";
    for (size_t i = 0; i < out.absent.size(); ++i) settings += std::string(i ? ", " : "") + "\"" + out.absent[i] + "\"";
    settings += "], \"within_patch_order\": \"decreasing |value|, then location\"}";
    m.settings = settings;
    m.writer = std::string("btfz ") + BTFZ_VERSION_STRING + " import-sparsebtf";
    return out;
}

EnsembleSet import_sparsebtf_dictionaries(const std::string& dict_dir) {
    std::error_code ec;
    if (!fs::is_directory(dict_dir, ec)) throw std::runtime_error(dict_dir + ": not a folder (the dictionaries folder)");
    EnsembleSet set;
    const char names[3] = {'Y', 'U', 'V'};
    const uint32_t taus[3] = {885, 64, 64};  // the published "SparseBTF (32)" setting
    for (int c = 0; c < 3; ++c) {
        const std::string path = (fs::path(dict_dir) / (std::string("DictEnsOrth4D") + names[c] + ".bin")).string();
        if (!fs::exists(path, ec)) continue;
        EnsembleChannel ch;
        ch.name = names[c];
        ch.tau = taus[c];
        ch.epsilon = 1e-5f;
        ch.ensemble = read_release_dictionaries(path, kK);
        set.channels.push_back(std::move(ch));
    }
    if (set.channels.empty())
        throw std::runtime_error(dict_dir + ": holds none of DictEnsOrth4DY.bin, DictEnsOrth4DU.bin, DictEnsOrth4DV.bin");
    set.training_json = "{\"writer\": \"btfz import-sparsebtf\", \"source\": \"SparseBTF reference release "
                        "dictionaries (fp16, K = 8), trained on UBO2014 materials\", \"parameters\": {\"log\": 1, "
                        "\"yuv\": 1, \"normalize\": 1}}";
    return set;
}

}  // namespace btfz::io
