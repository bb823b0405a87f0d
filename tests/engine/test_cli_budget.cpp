// btfz compress --budget-latents / --budget-bytes through the binary: the file fits the budget and
// lands close to it, the report matches the file and the error of what the file decodes to, more
// bytes give less error, a linked ensemble leaves the dictionaries out of the count, and bad input
// gets a message naming what is wrong, a non-zero exit and no output file.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

using btfz_cli::kBtfz;
using btfz_cli::Run;
using btfz_cli::slurp;

Run run(const std::string& args, bool with_stderr = true) { return btfz_cli::run_merged("cli_budget", args, with_stderr); }
fs::path scratch(const char* name) { return btfz_cli::scratch("btfz_cli_budget_", name); }
size_t files_in(const fs::path& d) {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(d)) n += e.is_regular_file();
    return n;
}
// The number after "key": in a JSON text, searching from `from` (NaN when absent).
double number(const std::string& json, const std::string& key, size_t from = 0) {
    const size_t at = json.find("\"" + key + "\": ", from);
    if (at == std::string::npos) return std::nan("");
    return std::strtod(json.c_str() + at + key.size() + 4, nullptr);
}
size_t channel_at(const std::string& json, char name) {
    return json.find(std::string("{\"name\": \"") + name + "\"");
}
}  // namespace

TEST_CASE("cli budget: the file fits, lands close, and reports the error of the decoded file") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("fit");
    const std::string out = (d / "m.btfz").string();
    // 20 x 17 texels: the bottom row of patches is partly outside the image.
    const std::string src = "synth:leather,size=20x17,sampling=small,seed=4";
    const Run r = run("compress " + src + " --dicts 1 --budget-latents 30 --json --quiet --out " + out, false);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    const uint64_t budget = 30 * 2 * 20 * 17;
    const uint64_t bytes = fs::file_size(out);
    CHECK(number(r.out, "budget_bytes") == double(budget));
    CHECK(number(r.out, "bytes") == double(bytes));
    CHECK(bytes <= budget);
    CHECK(double(bytes) >= 0.97 * double(budget));
    CHECK(number(r.out, "latents_per_texel") == Approx(double(bytes) / (2.0 * 20 * 17)).epsilon(1e-5));
    CHECK(number(r.out, "bytes_per_texel") == Approx(double(bytes) / (20.0 * 17)).epsilon(1e-5));
    CHECK(number(r.out, "bytes_with_dictionaries") == double(bytes));
    CHECK(number(r.out, "bytes_without_dictionaries") < double(bytes));
    CHECK(r.out.find("\"dictionaries_embedded\": true") != std::string::npos);

    // Decode every texel at every pair with the format's Evaluator and compare with the source,
    // pre-processed with the file's own statistics (the normalised space).
    const Material m = read_material(out);
    REQUIRE(m.channels.size() == 3);
    auto source = io::open_source(src);
    io::PatchStream stream(*source, m.pre, 10, 10);
    const Shape shape = m.shape();
    const uint32_t P = m.patch_count();
    REQUIRE(P == 4);
    std::vector<float> X[3];
    for (auto& x : X) x.resize(P * shape.size());
    stream.read(0, P, X[0].data(), X[1].data(), X[2].data());
    const Evaluator ev(m);
    uint64_t total = 0;
    for (uint32_t c = 0; c < 3; ++c) {
        double err = 0;
        uint64_t n = 0;
        for (uint32_t y = 0; y < m.height; ++y)
            for (uint32_t x = 0; x < m.width; ++x)
                for (uint32_t v = 0; v < shape.nV; ++v)
                    for (uint32_t l = 0; l < shape.nL; ++l) {
                        const uint32_t p = x / 10 + 2 * (y / 10);
                        const double dv = X[c][p * shape.size() + shape.index(x % 10, y % 10, l, v)];
                        const double rv = ev.value(c, x, y, l, v);
                        err += (dv - rv) * (dv - rv);
                        ++n;
                    }
        const size_t at = channel_at(r.out, "YUV"[c]);
        REQUIRE(at != std::string::npos);
        INFO("channel " << "YUV"[c] << " evaluator MSE " << err / n);
        CHECK(number(r.out, "error", at) == Approx(err / n).epsilon(1e-4));
        CHECK(number(r.out, "coefficients", at) == double(m.channels[c].locations.size()));
        total += m.channels[c].locations.size();
    }
    CHECK(number(r.out, "coefficients", r.out.find("\"coefficients\": ", r.out.find("]"))) == double(total));
    // The counts vary per patch (the format stores one per patch).
    const auto& y = m.channels[0].counts;
    CHECK(*std::max_element(y.begin(), y.end()) > *std::min_element(y.begin(), y.end()));
    // The text report states the budget, the size and both ways of counting the dictionaries.
    const Run t = run("compress " + src + " --dicts 1 --budget-latents 30 --quiet --out " + out, false);
    REQUIRE(t.rc == 0);
    CHECK(t.out.find("budget " + std::to_string(budget) + " bytes (30 latents per texel): file " +
                     std::to_string(fs::file_size(out)) + " bytes") != std::string::npos);
    CHECK(t.out.find("naming a shared ensemble file") != std::string::npos);
    // The other spaces also fit the budget.
    for (const char* space : {"normalised", "linear-rgb"}) {
        const Run s = run("compress " + src + " --dicts 1 --budget-latents 30 --budget-space " + space +
                              " --json --quiet --out " + out,
                          false);
        INFO(s.out);
        REQUIRE(s.rc == 0);
        CHECK(s.out.find(std::string("\"budget_space\": \"") + space + "\"") != std::string::npos);
        CHECK(fs::file_size(out) <= budget);
        CHECK(double(fs::file_size(out)) >= 0.97 * double(budget));
    }
}

TEST_CASE("cli budget: a larger budget gives a smaller error") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("larger");
    double last_err = 1e300, last_snr = -1e300;
    for (int n : {22, 30, 45}) {
        const std::string out = (d / ("m" + std::to_string(n) + ".btfz")).string();
        const Run r = run("compress synth:stone,size=20,sampling=small --dicts 1 --budget-latents " + std::to_string(n) +
                              " --json --quiet --out " + out,
                          false);
        INFO(r.out);
        REQUIRE(r.rc == 0);
        CHECK(fs::file_size(out) <= uint64_t(n) * 2 * 400);
        const double err = number(r.out, "weighted_error"), snr = number(r.out, "snr_db");
        CHECK(err < last_err);
        CHECK(snr > last_snr);
        last_err = err;
        last_snr = snr;
    }
}

TEST_CASE("cli budget: with --link-ensemble the budget counts the material alone") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("link");
    EnsembleSet es;
    for (int c = 0; c < 3; ++c)
        es.channels.push_back(EnsembleChannel{"YUV"[c], 64, 1e-5f,
                                              engine::random_orthonormal_ensemble(2, Shape{10, 10, 25, 25}, 30 + c)});
    const std::string ens = (d / "ens.btfz").string(), out = (d / "m.btfz").string();
    write_ensemble(ens, es);
    const uint64_t budget = 16000;
    const Run r = run("compress synth:fabric,size=20,sampling=small --ensemble " + ens +
                          " --link-ensemble --budget-bytes " + std::to_string(budget) + " --json --quiet --out " + out,
                      false);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    const uint64_t bytes = fs::file_size(out);
    CHECK(bytes <= budget);
    CHECK(double(bytes) >= 0.97 * double(budget));
    CHECK(r.out.find("\"dictionaries_embedded\": false") != std::string::npos);
    CHECK(number(r.out, "bytes_without_dictionaries") == double(bytes));
    CHECK(number(r.out, "ensemble_file_bytes") == double(fs::file_size(ens)));
    // Embedding the two fp16 dictionaries per channel adds up to their 2 bytes x 2 x (100 + 100 +
    // 625 + 625) x 3 channels = 17400 bytes (less after zstd).
    CHECK(number(r.out, "bytes_with_dictionaries") > double(bytes) + 12000);
    CHECK(number(r.out, "bytes_with_dictionaries") < double(bytes) + 17400 + 200);
    const Material m = read_material(out);  // resolved from the folder by content hash
    CHECK(m.K == 2);
    // The same budget with the dictionaries embedded is below the file without coefficients.
    const Run e = run("compress synth:fabric,size=20,sampling=small --ensemble " + ens + " --budget-bytes " +
                      std::to_string(budget) + " --quiet --out " + (d / "e.btfz").string());
    INFO(e.out);
    CHECK(e.rc != 0);
    CHECK(e.out.find("smaller than the") != std::string::npos);
    CHECK(!fs::exists(d / "e.btfz"));
}

TEST_CASE("cli budget: bad budgets are refused without leaving a file") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("bad");
    const auto ed = scratch("bad_ens");
    EnsembleSet es;
    for (int c = 0; c < 3; ++c)
        es.channels.push_back(EnsembleChannel{"YUV"[c], 64, 1e-5f,
                                              engine::random_orthonormal_ensemble(1, Shape{10, 10, 25, 25}, 40 + c)});
    const std::string ens = (ed / "small.btfz").string();
    write_ensemble(ens, es);
    const std::string src = "compress synth:leather,size=20,sampling=small --dicts 1";
    const std::string out = " --quiet --out " + (d / "x.btfz").string();
    struct Bad { std::string args; std::string says; };
    const Bad cases[] = {
        {src + " --budget-latents 0" + out, "--budget-latents 0 must be a finite number > 0"},
        {src + " --budget-latents -4" + out, "--budget-latents -4 must be"},
        {src + " --budget-latents abc" + out, "--budget-latents: 'abc' is not a number"},
        {src + " --budget-latents nan" + out, "--budget-latents nan must be a finite number"},
        {src + " --budget-latents inf" + out, "--budget-latents inf must be a finite number"},
        {src + " --budget-bytes 0" + out, "--budget-bytes 0 must be > 0"},
        {src + " --budget-bytes -100" + out, "--budget-bytes -100 must be > 0"},
        {src + " --budget-bytes 12kB" + out, "--budget-bytes: '12kB' is not an integer"},
        {src + " --budget-bytes 2000" + out, "budget of 2000 bytes"},            // below the dictionaries alone
        {src + " --budget-latents 4" + out, "smaller than the"},                 // 3200 bytes: the same
        {src + " --budget-latents 20 --tau 50" + out, "exclusive"},
        {src + " --budget-latents 20 --budget-bytes 9000" + out, "exclusive"},
        {src + " --budget-latents 20 --budget-weights 1,1" + out, "--budget-weights '1,1': expected Y,U,V"},
        {src + " --budget-latents 20 --budget-weights 1,0,1" + out, "'0' must be a finite number > 0"},
        {src + " --budget-weights 1,1,1" + out, "--budget-weights needs --budget-latents or --budget-bytes"},
        {src + " --budget-latents 20 --budget-tau-max 0" + out, "--budget-tau-max 0 must be 1..65535"},
        {src + " --budget-latents 20 --budget-space rgb" + out, "expected log-rgb, normalised or linear-rgb"},
        {src + " --budget-latents 20 --budget-space normalised --budget-weights 1,1,1" + out, "exclusive"},
        {src + " --budget-space linear-rgb" + out, "--budget-space needs --budget-latents or --budget-bytes"},
        {src + " --budget-latents 20 --link-ensemble" + out, "--link-ensemble needs --ensemble"},
        {src + " --border-refit 2" + out, "--border-refit needs --budget-latents or --budget-bytes"},
        {src + " --budget-latents 20 --border-refit -1" + out, "--border-refit -1 must be a finite number >= 0"},
        {src + " --budget-latents 20 --border-refit nan" + out, "--border-refit nan must be a finite number"},
        {src + " --border-refit auto" + out, "--border-refit auto needs --budget-latents or --budget-bytes"},
        {src + " --budget-latents 20 --border-refit Auto" + out, "--border-refit: 'Auto' is not a number"},
        {src + " --budget-latents 20 --seam-target 0.1" + out, "--seam-target is for --border-refit auto"},
        {src + " --budget-latents 20 --border-refit auto --seam-target -1" + out,
         "--seam-target -1 must be a finite number >= 0"},
        {src + " --budget-latents 20 --border-refit auto --seam-pairs 0" + out, "--seam-pairs 0 must be at least 1"},
        {src + " --budget-latents 20 --border-refit auto --channels Y" + out, "it needs --channels YUV"},
        {src + " --budget-latents 20 --chroma-offset 0.1" + out, "it needs --ratio-chroma on (the command line's --chroma ratio)"},
        {src + " --budget-latents 20 --chroma auto --chroma-offset 0.1" + out, "--chroma-offset is the ratio-chroma offset"},
        {src + " --budget-latents 20 --chroma ratio --chroma-offset 0" + out, "--chroma-offset 0 must be a finite number > 0"},
        {src + " --budget-latents 20 --chroma ratio --chroma-offset big" + out, "--chroma-offset: 'big' is not a number"},
        {"compress synth:leather,size=20,sampling=rings:2 --ensemble " + ens + " --budget-latents 20" + out,
         "do not match the source's data points 10x10x7x7"},
    };
    for (const auto& b : cases) {
        const Run r = run(b.args);
        INFO(b.args << "\n" << r.out);
        CHECK(r.rc != 0);
        CHECK(r.out.find(b.says) != std::string::npos);
        CHECK(files_in(d) == 0);
    }
}
