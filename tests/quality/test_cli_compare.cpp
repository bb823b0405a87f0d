// btfz compare through the binary: JSON keys, and bad input (missing files, other size or
// sampling, bad options, a Gram matrix above the limit) with a message, a non-zero exit and no
// heatmap file.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "cli_run.hpp"
#include "btfz/format.hpp"
#include "btfz/io/source.hpp"
#include "quality/quality_fixture.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

using btfz_cli::kBtfz;
using btfz_cli::Run;
using btfz_cli::slurp;

Run run(const std::string& args) { return btfz_cli::run_merged("cli_compare", args); }
fs::path scratch(const char* name) { return btfz_cli::scratch("btfz_cli_", name); }
// The source itself as an identity material (patch 2 x 2), every value rounded to fp16.
void write_copy(const std::string& spec, const std::string& path) {
    auto src = io::open_source(spec);
    const uint32_t P = uint32_t(src->lights().size() * src->views().size());
    std::vector<std::vector<float>> rgb(P, std::vector<float>(3 * src->width() * src->height()));
    for (uint32_t j = 0; j < P; ++j) src->read_image(j % src->lights().size(), j / src->lights().size(), rgb[j].data());
    write_material(path, btfz_quality::identity_material(src->width(), src->height(), 2, 2, src->lights(),
                                                         src->views(), rgb));
}
}  // namespace

TEST_CASE("cli compare: JSON figures and the baseline, a heatmap EXR") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("compare_json");
    const std::string spec = "synth:fabric,size=12x10,sampling=small", file = (d / "m.btfz").string();
    write_copy(spec, file);
    const Run r = run("compare " + spec + " " + file + " --json --pairs 30 --baseline pca --heatmap " +
                      (d / "err.exr").string());
    // One transform: three candidates at most, all of it.
    const Run one = run("compare " + spec + " " + file + " --json --pairs 5 --baseline pca --pca-transform logY-U/Y-V/Y");
    INFO(one.out);
    CHECK(one.rc == 0);
    CHECK(one.out.find("\"transform\": \"logY-U/Y-V/Y\"") != std::string::npos);
    CHECK(one.out.find("\"rgb\"") == std::string::npos);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    for (const char* key : {"\"psnr_rgb\"", "\"psnr_log\"", "\"mre\"", "\"bytes\"", "\"bytes_per_texel\"",
                            "\"seam_score\"", "\"colour_error\"", "\"baseline\": {", "\"transform\"", "\"candidates\""})
        CHECK(r.out.find(key) != std::string::npos);
    CHECK(r.out.find("\"bytes\": " + std::to_string(fs::file_size(file))) != std::string::npos);
    CHECK(r.out.find("\"pairs\": 30") != std::string::npos);
    CHECK(fs::exists(d / "err.exr"));
    // Well-formed JSON without duplicate keys (python3 is part of the test setup; skipped without it).
    auto json_ok = [&](const std::string& text) {
        if (std::system("python3 -c 'import json' > /dev/null 2>&1") != 0) return true;
        std::ofstream(d / "out.json") << text;
        const std::string check =
            "python3 -c \"import json,sys\n"
            "def once(p):\n"
            "    k=[a for a,_ in p]\n"
            "    assert len(k)==len(set(k)), k\n"
            "    return dict(p)\n"
            "json.load(open(sys.argv[1]), object_pairs_hook=once)\" " +
            (d / "out.json").string();
        return std::system(check.c_str()) == 0;
    };
    CHECK(json_ok(r.out));
    // PNG: 8-bit grey, btfz and PCA side by side with a 4-texel gap (signature and IHDR checked).
    const Run png = run("compare " + spec + " " + file + " --quiet --pairs 5 --baseline pca --heatmap " +
                        (d / "err.png").string());
    INFO(png.out);
    REQUIRE(png.rc == 0);
    {
        std::ifstream f(d / "err.png", std::ios::binary);
        std::vector<unsigned char> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        REQUIRE(b.size() > 33);
        CHECK(std::equal(b.begin(), b.begin() + 8, std::vector<unsigned char>{0x89, 'P', 'N', 'G', 13, 10, 26, 10}.begin()));
        auto be32 = [&](size_t o) { return uint32_t(b[o]) << 24 | uint32_t(b[o + 1]) << 16 | uint32_t(b[o + 2]) << 8 | b[o + 3]; };
        CHECK(be32(16) == 2 * 12 + 4);  // width
        CHECK(be32(20) == 10);          // height
        CHECK(int(b[24]) == 8);         // bit depth
        CHECK(int(b[25]) == 0);         // grey
    }
    // A sweep in latents per texel: 2 bytes x 120 texels each.
    const Run sw = run("compare " + spec + " " + file + " --json --pairs 5 --baseline pca --baseline-latents 20,40");
    INFO(sw.out);
    CHECK(sw.rc == 0);
    CHECK(sw.out.find("\"baseline_sweep\"") != std::string::npos);
    CHECK(sw.out.find("\"budget\": 4800") != std::string::npos);
    CHECK(sw.out.find("\"budget\": 9600") != std::string::npos);
    CHECK(json_ok(sw.out));
    // Text form names both.
    const Run t = run("compare " + spec + " " + file + " --pairs 5 --quiet");
    INFO(t.out);
    CHECK(t.rc == 0);
    CHECK(t.out.find("btfz     PSNR") != std::string::npos);
}

TEST_CASE("cli compare: a material naming an external ensemble counts its fp16 dictionaries") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("compare_external");
    const std::string spec = "synth:leather,size=6x4,sampling=small";
    auto src = io::open_source(spec);
    std::vector<std::vector<float>> rgb(625, std::vector<float>(3 * 24));
    for (uint32_t j = 0; j < 625; ++j) src->read_image(j % 25, j / 25, rgb[j].data());
    const Material m = btfz_quality::identity_material(6, 4, 2, 2, src->lights(), src->views(), rgb);
    EnsembleSet e;
    for (const auto& c : m.channels) e.channels.push_back(EnsembleChannel{c.name, c.tau, c.epsilon, c.ensemble});
    const std::string ens = (d / "ens.btfz").string(), file = (d / "m.btfz").string();
    write_ensemble(ens, e);
    WriteOptions opt;
    opt.external_ensemble = ens;
    write_material(file, m, opt);
    const Run r = run("compare " + spec + " " + file + " --json --pairs 3");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    // K = 1 per channel: 2^2 + 2^2 + 25^2 + 25^2 = 1258 fp16 values, 3 channels.
    const uint64_t dict = 3 * 2 * 1258, size = fs::file_size(file);
    CHECK(r.out.find("\"external_dictionary_bytes\": " + std::to_string(dict)) != std::string::npos);
    CHECK(r.out.find("\"bytes\": " + std::to_string(size + dict)) != std::string::npos);
    CHECK(r.out.find("\"file_bytes\": " + std::to_string(size)) != std::string::npos);
}

TEST_CASE("cli compare: bad input gives a message, a non-zero exit and no output file") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("compare_bad");
    const std::string spec = "synth:stone,size=12x10,sampling=small", file = (d / "m.btfz").string();
    write_copy(spec, file);
    const std::string heat = (d / "h.exr").string();
    struct Case {
        std::string args;
        int rc;
        std::string says;
    };
    const std::vector<Case> cases = {
        {"compare " + spec + " " + (d / "none.btfz").string(), 2, "none.btfz"},
        {"compare " + (d / "none.btf").string() + " " + file, 2, "none.btf: no such file"},
        {"compare synth:stone,size=12x11,sampling=small " + file, 4, "12 x 11 texels, the .btfz 12 x 10"},
        {"compare synth:stone,size=12x10,sampling=rings:3 " + file, 4, "19 light directions, the .btfz 25"},
        {"compare synth:nothing " + file, 4, "nothing"},
        {"compare " + spec + " " + file + " --pairs 0", 1, "--pairs 0"},
        {"compare " + spec + " " + file + " --pairs some", 1, "not an integer"},
        {"compare " + spec + " " + file + " --baseline svd", 1, "only 'pca'"},
        {"compare " + spec + " " + file + " --heatmap x.tif", 1, "expected a .exr or .png file"},
        {"compare " + spec + " " + file + " --baseline pca --pca-transform rgb,hsv", 1, "unknown transform 'hsv'"},
        {"compare " + spec + " " + file + " --pca-transform rgb", 1, "needs --baseline pca"},
        {"compare " + spec + " " + file + " --baseline-latents 8", 1, "--baseline-latents needs --baseline pca"},
        {"compare " + spec + " " + file + " --baseline pca --baseline-bytes 1000,-3", 1, "'-3': expected a positive"},
        {"compare " + spec + " " + file + " --baseline pca --baseline-bytes 100", 4, "100 bytes does not hold one component"},
        {"compare " + spec, 1, "expected SRC and FILE.btfz"},
        {"compare " + spec + " " + file + " --bogus 1", 1, "unknown option --bogus"},
        // 300 texels < 625 pairs: a 300 x 300 Gram, 0.7 MiB, twice that above 1 MiB.
        {"compare synth:stone,size=20x15,sampling=small " + (d / "big.btfz").string() +
             " --baseline pca --memory-limit 1", 4, "exceeds the memory limit of 1 MiB"},
    };
    write_copy("synth:stone,size=20x15,sampling=small", (d / "big.btfz").string());
    for (const auto& c : cases) {
        // The case's own options come last, so they win over this --heatmap.
        const Run r = run("compare --heatmap " + heat + c.args.substr(7));
        INFO(c.args << "\n" << r.out);
        CHECK(r.rc == c.rc);
        CHECK(r.out.find(c.says) != std::string::npos);
        CHECK_FALSE(fs::exists(heat));
    }
    // A corrupt .btfz: exit 3 (invalid file).
    {
        std::ofstream f(d / "bad.btfz", std::ios::binary);
        f << "not a btfz file at all, just text";
    }
    const Run r = run("compare " + spec + " " + (d / "bad.btfz").string() + " --heatmap " + heat);
    INFO(r.out);
    CHECK(r.rc == 3);
    CHECK_FALSE(fs::exists(heat));
}
