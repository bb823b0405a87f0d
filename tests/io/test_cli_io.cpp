// The io subcommands end to end through the btfz binary: export values, refusals with a non-zero
// exit and no output file, import-sparsebtf, bench sources. Skipped when the binary is not built.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "btfz/colour.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "dfmf_writer.hpp"
#include "test_helpers.hpp"

using namespace btfz;
using namespace btfz::io;
namespace fs = std::filesystem;

namespace {
const std::string kBtfz = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";

struct Run {
    int rc;
    std::string out;
};
Run btfz_run(const std::string& args, const fs::path& dir) {
    const std::string log = (dir / "cmd.log").string();
    const int st = std::system((kBtfz + " " + args + " > '" + log + "' 2>&1").c_str());
    std::ifstream f(log);
    std::stringstream ss;
    ss << f.rdbuf();
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}
// Nothing but the expected files: no partial outputs, no temporaries.
size_t exr_files(const fs::path& dir) {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().find(".exr") != std::string::npos;
    return n;
}
}  // namespace

TEST_CASE("cli: btfz export of a synthetic source", "[io][cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto dir = btfz_test::scratch("cli_export");
    const std::string spec = "synth:leather,size=24x20,seed=5";
    Run r = btfz_run("export " + spec + " --light 13 --view 6 --out " + (dir / "rgb.exr").string(), dir);
    REQUIRE(r.rc == 0);
    const auto src = open_source(spec);
    std::vector<float> want(3 * 24 * 20);
    src->read_image(13, 6, want.data());
    const ExrImage got = read_exr_rgb((dir / "rgb.exr").string());
    CHECK(got.width == 24);
    CHECK(got.height == 20);
    CHECK(got.data == want);

    r = btfz_run("export " + spec + " --light 13 --view 6 --channel U --space log --out " + (dir / "u.exr").string(), dir);
    REQUIRE(r.rc == 0);
    const ExrImage u = read_exr((dir / "u.exr").string());
    REQUIRE(u.channels == std::vector<std::string>{"Y"});
    Preprocess pre;
    pre.normalize = false;  // log + YUV
    for (uint32_t t = 0; t < 24 * 20; t += 37) {
        const float rgb[3] = {want[t], want[480 + t], want[960 + t]};
        float c[3];
        forward_sample(pre, 0, rgb, c);
        CHECK(u.data[t] == Approx(c[1]).margin(1e-6));
    }
    uint32_t w = 0, h = 0;
    CHECK_THROWS_WITH(exr_rgb_size((dir / "u.exr").string(), w, h), Catch::Contains("no channel 'R'"));

    // Refusals: bad index, unknown preset, bad channel; exit status non-zero, no file written.
    r = btfz_run("export " + spec + " --light 25 --view 0 --out " + (dir / "bad1.exr").string(), dir);
    CHECK(r.rc == 1);
    CHECK_THAT(r.out, Catch::Contains("--light 25"));
    r = btfz_run("export synth:velvet --light 0 --view 0 --out " + (dir / "bad2.exr").string(), dir);
    CHECK(r.rc == 4);
    CHECK_THAT(r.out, Catch::Contains("unknown preset 'velvet'"));
    r = btfz_run("export " + spec + " --light 0 --view 0 --channel W --out " + (dir / "bad3.exr").string(), dir);
    CHECK(r.rc == 1);
    r = btfz_run("export synth:stone,size=8,tint=red --light 0 --view 0 --out " + (dir / "bad4.exr").string(), dir);
    CHECK(r.rc == 4);
    CHECK_THAT(r.out, Catch::Contains("unknown key 'tint'"));
    CHECK(exr_files(dir) == 2);
}

TEST_CASE("cli: a truncated .btf fails cleanly", "[io][cli][bad]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto dir = btfz_test::scratch("cli_btf");
    btfz_test::DfmfFile f;
    f.width = 4; f.height = 3;
    f.lights = {{0.f, 0.f}, {0.5f, 1.f}};
    f.views = {{0.f, 0.f}};
    for (int c = 0; c < 3; ++c) {
        btfz_test::DfmfChannel ch;
        ch.k = 1;
        ch.U = {0.5, 0.25};
        ch.SxV.assign(12, 0.5 + 0.1 * c);
        f.channels.push_back(ch);
    }
    auto b = f.bytes();
    btfz_test::write_bytes(dir / "ok.btf", b);
    b.resize(b.size() - 5);
    btfz_test::write_bytes(dir / "cut.btf", b);
    Run r = btfz_run("export " + (dir / "ok.btf").string() + " --light 1 --view 0 --out " + (dir / "ok.exr").string(), dir);
    REQUIRE(r.rc == 0);
    const ExrImage img = read_exr_rgb((dir / "ok.exr").string());
    CHECK(img.data[0] == Approx(0.25 * 0.5));
    r = btfz_run("export " + (dir / "cut.btf").string() + " --light 1 --view 0 --out " + (dir / "cut.exr").string(), dir);
    CHECK(r.rc == 4);
    CHECK_THAT(r.out, Catch::Contains("cut.btf") && Catch::Contains("truncated"));
    CHECK(exr_files(dir) == 1);
}

TEST_CASE("cli: import-sparsebtf then export U, rgb refused", "[io][cli][import]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    if (!btfz_test::have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const auto dir = btfz_test::scratch("cli_import");
    const std::string out = (dir / "carpet07.btfz").string();
    Run r = btfz_run("import-sparsebtf --dictionaries " + btfz_test::shared_data("dictionaries") + " --coefficients " +
                         btfz_test::shared_data("carpet07") + " --material carpet07 --angles " +
                         btfz_test::shared_data("bonn_angles.bin") + " --out " + out, dir);
    REQUIRE(r.rc == 0);
    CHECK_THAT(r.out, Catch::Contains("channel Y: no Coeffs_BTF_carpet07") && Catch::Contains("absent: Y"));
    r = btfz_run("export " + out + " --light 20 --view 33 --channel U --space normalized --out " + (dir / "un.exr").string(), dir);
    REQUIRE(r.rc == 0);
    r = btfz_run("export " + out + " --light 20 --view 33 --channel U --out " + (dir / "ul.exr").string(), dir);
    REQUIRE(r.rc == 0);
    {
        const Material m = read_material(out);
        const Evaluator ev(m);
        const ExrImage un = read_exr((dir / "un.exr").string()), ul = read_exr((dir / "ul.exr").string());
        const uint32_t j = 20 + 151 * 33;
        for (auto [x, y] : {std::pair<uint32_t, uint32_t>{0, 0}, {17, 300}, {399, 399}, {250, 3}}) {
            const float v = ev.value(0, x, y, 20, 33);
            CHECK(un.data[y * 400 + x] == v);
            CHECK(ul.data[y * 400 + x] == Approx(m.pre.mean[j] + m.pre.stddev[j] * v).margin(1e-6));
        }
    }
    r = btfz_run("export " + out + " --light 20 --view 33 --out " + (dir / "rgb.exr").string(), dir);
    CHECK(r.rc == 3);  // the same refusal exits 3 from render too (cli.hpp's table)
    CHECK_THAT(r.out, Catch::Contains("only channel(s) U, V"));
    r = btfz_run("export " + out + " --light 20 --view 33 --channel Y --out " + (dir / "y.exr").string(), dir);
    CHECK(r.rc != 0);
    CHECK(!fs::exists(dir / "rgb.exr"));
    CHECK(!fs::exists(dir / "y.exr"));
    CHECK(exr_files(dir) == 2);
    r = btfz_run("import-sparsebtf --dictionaries " + btfz_test::shared_data("dictionaries") + " --coefficients " +
                     btfz_test::shared_data("carpet07") + " --material nothing --angles " +
                     btfz_test::shared_data("bonn_angles.bin") + " --out " + (dir / "none.btfz").string(), dir);
    CHECK(r.rc != 0);
    CHECK(!fs::exists(dir / "none.btfz"));
}

TEST_CASE("cli: bench sources reports peak memory per size", "[io][cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto dir = btfz_test::scratch("cli_bench");
    const Run r = btfz_run("bench sources --preset leather --sizes 16,48 --batch 4 --json", dir);
    REQUIRE(r.rc == 0);
    CHECK_THAT(r.out, Catch::Contains("\"size\": 48") && Catch::Contains("peak_rss_kib") && Catch::Contains("peak_ratio_last_first"));
}

// The streaming writer (issue 10): compressing a 9x larger material through pipeline::compress
// keeps the same peak memory, and every file was written and removed (bytes > 0 per run).
TEST_CASE("cli: bench sources --compress: peak memory does not grow with the material", "[io][cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto dir = btfz_test::scratch("cli_bench_compress");
    const Run r = btfz_run("bench sources --compress --preset leather --sizes 40,120 --batch 4 --json", dir);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK_THAT(r.out, Catch::Contains("\"mode\": \"compress\"") && Catch::Contains("\"patches\": 144"));
    const size_t at = r.out.find("\"peak_ratio_last_first\": ");
    REQUIRE(at != std::string::npos);
    const double ratio = std::stod(r.out.substr(at + 25));
    CHECK(ratio < 1.15);  // 9x the texels and coefficients
    CHECK(r.out.find("\"bytes\": 0,") == std::string::npos);
}

// The published dictionaries as an ensemble file (data/ensembles/README.md: the UBO2014 route):
// every channel, the release's shape, the published pre-processing recorded so compress follows it.
TEST_CASE("cli: import-sparsebtf --ensemble-out writes the published dictionaries as an ensemble", "[io][cli][import]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    if (!btfz_test::have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const auto dir = btfz_test::scratch("cli_import_ensemble");
    const std::string out = (dir / "published.btfz").string();
    Run r = btfz_run("import-sparsebtf --dictionaries " + btfz_test::shared_data("dictionaries") + " --ensemble-out " +
                         out + " --json", dir);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("\"channels\": \"YUV\"") != std::string::npos);
    const EnsembleSet e = read_ensemble(out);
    REQUIRE(e.channels.size() == 3);
    CHECK(e.channels[0].ensemble.shape == Shape{10, 10, 151, 151});
    CHECK(e.channels[0].ensemble.K == 8);
    CHECK(e.channels[0].tau == 885);
    CHECK(e.channels[1].tau == 64);
    const auto pre = io::ensemble_preprocess(e.training_json);
    REQUIRE(pre.has_value());
    CHECK(pre->log);
    CHECK(pre->yuv);
    CHECK(pre->normalize);
    // Misuse: material options beside it, and a folder without dictionaries; no file either way.
    const std::string bad = (dir / "bad.btfz").string();
    CHECK(btfz_run("import-sparsebtf --dictionaries " + btfz_test::shared_data("dictionaries") + " --ensemble-out " + bad +
                       " --material carpet07", dir).rc == 1);
    CHECK(btfz_run("import-sparsebtf --dictionaries " + dir.string() + " --ensemble-out " + bad, dir).rc != 0);
    CHECK(!fs::exists(bad));
}
