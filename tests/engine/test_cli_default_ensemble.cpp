// compress follows its ensemble's pre-processing, and finds a shipped default ensemble by shape
// (data/ensembles/index.txt under BTFZ_DATA_DIR) when none is given.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "btfz/format.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {
const std::string kBtfz = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";

struct Result {
    int rc;
    std::string out;
};
Result btfz_cmd(const std::string& args, const std::string& env = "") {
    const std::string log =
        (fs::temp_directory_path() / ("btfz_cli_default_ens." + std::to_string(::getpid()) + ".log")).string();
    const int st = std::system((env + " " + kBtfz + " " + args + " > '" + log + "' 2>&1").c_str());
    std::ifstream f(log);
    std::stringstream ss;
    ss << f.rdbuf();
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

// A pick option (--chroma, --normalize) at the budget: a bad value is refused naming it, the pick
// without a budget is refused, and neither leaves a file.
void check_pick_refusals(const fs::path& d, const std::string& src, const std::string& opt, const std::string& bad_value) {
    const std::string opts = " --no-log --joint-rank 16 --budget-latents 16 --quiet --out ";
    const Result bad = btfz_cmd("compress " + src + " " + opt + " " + bad_value + opts + (d / "x.btfz").string());
    CHECK(bad.rc == 1);
    CHECK(bad.out.find(opt + " '" + bad_value + "'") != std::string::npos);
    const Result nobudget = btfz_cmd("compress " + src + " " + opt + " auto --no-log --joint-rank 16 --tau 20 --quiet --out " +
                                     (d / "y.btfz").string());
    CHECK(nobudget.rc != 0);
    CHECK(nobudget.out.find("budget") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    CHECK(!fs::exists(d / "y.btfz"));
}
}  // namespace

TEST_CASE("cli: compress takes the ensemble's pre-processing and the default ensemble by shape", "[cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const fs::path d = fs::temp_directory_path() / ("btfz_cli_default_ens_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d / "ensembles");
    const std::string src = "synth:stone,size=8,sampling=small";
    const std::string ens = (d / "ensembles" / "lin.btfz").string();
    Result r = btfz_cmd("train --input " + src + ",seed=2 --no-log --dicts 2 --tau 16 --patch 4x4 --max-iterations 2 "
                        "--max-rounds 2 --out " + ens);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    // The ensemble was trained without the log: compress follows it.
    const std::string m1 = (d / "m1.btfz").string();
    r = btfz_cmd("compress " + src + " --ensemble " + ens + " --patch 4x4 --tau 16 --quiet --out " + m1);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(!read_material(m1).pre.log);
    CHECK(read_material(m1).pre.yuv);
    // Asking for another space than the ensemble's is refused, and writes nothing.
    const std::string m2 = (d / "m2.btfz").string();
    r = btfz_cmd("compress " + src + " --ensemble " + ens + " --no-yuv --patch 4x4 --tau 16 --quiet --out " + m2);
    CHECK(r.rc == 1);
    CHECK(r.out.find("was trained with") != std::string::npos);
    CHECK(!fs::exists(m2));
    // A default ensemble for this shape (4x4 patches, 'small' sampling) is used when none is given.
    const auto sh = read_ensemble(ens).channels.at(0).ensemble.shape;
    std::ofstream(d / "ensembles" / "index.txt") << "# test\nlin.btfz " << sh.m1 << " " << sh.m2 << " " << sh.nL << " "
                                                 << sh.nV << " 0 1 1 stone test ensemble\n";
    const std::string m3 = (d / "m3.btfz").string();
    r = btfz_cmd("compress " + src + " --patch 4x4 --tau 16 --out " + m3, "BTFZ_DATA_DIR='" + d.string() + "'");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("default ensemble") != std::string::npos);
    const Material a = read_material(m1), b = read_material(m3);
    CHECK(!b.pre.log);
    REQUIRE(a.channels.size() == b.channels.size());
    CHECK(a.channels[0].locations == b.channels[0].locations);  // same dictionaries, same data
    // --dicts asks for random dictionaries: the default is not used.
    r = btfz_cmd("compress " + src + " --patch 4x4 --tau 16 --dicts 2 --out " + m3, "BTFZ_DATA_DIR='" + d.string() + "'");
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("default ensemble") == std::string::npos);
    CHECK(read_material(m3).pre.log);
    fs::remove_all(d);
}

TEST_CASE("cli: compress writes v1.1 layered streams by default and v1.0 with --stream-encoding plain", "[cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const fs::path d = fs::temp_directory_path() / ("btfz_cli_streams_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string src = "synth:stone,size=8,sampling=small", opts = " --patch 4x4 --dicts 2 --tau 8 --quiet --out ";
    const std::string lay = (d / "l.btfz").string(), plain = (d / "p.btfz").string();
    REQUIRE(btfz_cmd("compress " + src + opts + lay).rc == 0);
    REQUIRE(btfz_cmd("compress " + src + " --stream-encoding plain" + opts + plain).rc == 0);
    CHECK(btfz_cmd("info " + lay).out.find("btfz 1.1 material") != std::string::npos);
    CHECK(btfz_cmd("info " + plain).out.find("btfz 1.0 material") != std::string::npos);
    const Material a = read_material(lay), b = read_material(plain);
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) CHECK(a.channels[c].locations.size() == b.channels[c].locations.size());
    const Result bad = btfz_cmd("compress " + src + " --stream-encoding zip" + opts + (d / "x.btfz").string());
    CHECK(bad.rc == 1);
    CHECK(bad.out.find("--stream-encoding") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    fs::remove_all(d);
}

TEST_CASE("cli: compress --chroma ratio writes CHRM (1.3; 1.4 normalised, with the budget's f16 table), --chroma auto picks, bad values refused", "[cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const fs::path d = fs::temp_directory_path() / ("btfz_cli_chroma_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string src = "synth:leather,size=20,sampling=rings:2", opts = " --no-log --joint-rank 16 --budget-latents 16 --quiet --out ";
    const std::string r = (d / "r.btfz").string(), a = (d / "a.btfz").string();
    // The own dictionaries with a budget are not normalised by default: CHRM, no NRMH, a 1.3 file.
    REQUIRE(btfz_cmd("compress " + src + " --chroma ratio" + opts + r).rc == 0);
    std::string info = btfz_cmd("info " + r).out;
    CHECK(info.find("btfz 1.3 material") != std::string::npos);
    CHECK(info.find("ratio chroma") != std::string::npos);
    CHECK(info.find("not normalised") != std::string::npos);
    CHECK(info.find("NRMH") == std::string::npos);
    CHECK(read_material(r).pre.ratio_chroma);
    // Normalised, the budget's f16 table of the per-pair deviations (NRMH, spec 6.12) makes it 1.4.
    REQUIRE(btfz_cmd("compress " + src + " --chroma ratio --normalize on" + opts + r).rc == 0);
    info = btfz_cmd("info " + r).out;
    CHECK(info.find("btfz 1.4 material") != std::string::npos);
    CHECK(info.find("ratio chroma") != std::string::npos);
    CHECK(info.find("NRMH") != std::string::npos);
    CHECK(read_material(r).pre.ratio_chroma);
    const Result pick = btfz_cmd("compress " + src + " --chroma auto --no-log --joint-rank 16 --budget-latents 16 --out " + a);
    REQUIRE(pick.rc == 0);
    CHECK(pick.out.find("of 2 candidates") != std::string::npos);
    check_pick_refusals(d, src, "--chroma", "lab");
    fs::remove_all(d);
}

TEST_CASE("cli: compress --normalize off|on|auto, auto picks, bad values and conflicts refused", "[cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const fs::path d = fs::temp_directory_path() / ("btfz_cli_normalize_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string src = "synth:brushed_metal,size=20,sampling=rings:2", opts = " --no-log --joint-rank 16 --budget-latents 16 --quiet --out ";
    const std::string off = (d / "off.btfz").string(), a = (d / "a.btfz").string();
    REQUIRE(btfz_cmd("compress " + src + " --normalize off" + opts + off).rc == 0);
    CHECK(!read_material(off).pre.normalize);
    REQUIRE(btfz_cmd("compress " + src + " --normalize on" + opts + off).rc == 0);
    CHECK(read_material(off).pre.normalize);
    const Result pick = btfz_cmd("compress " + src + " --normalize auto --no-log --joint-rank 16 --budget-latents 16 --out " + a);
    REQUIRE(pick.rc == 0);
    CHECK(pick.out.find("of 2 candidates") != std::string::npos);
    CHECK(pick.out.find("not normalised") != std::string::npos);  // brushed metal: off wins
    CHECK(!read_material(a).pre.normalize);
    check_pick_refusals(d, src, "--normalize", "maybe");
    const Result both = btfz_cmd("compress " + src + " --normalize off --no-normalize" + opts + (d / "x.btfz").string());
    CHECK(both.rc == 1);
    CHECK(both.out.find("give one") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    fs::remove_all(d);
}

TEST_CASE("cli: compress refuses conflicting options before any work and logs progress by lines", "[cli]") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const fs::path d = fs::temp_directory_path() / ("btfz_cli_conflicts_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string src = "synth:stone,size=8,sampling=small --patch 4x4";
    const std::string ens = (d / "e.btfz").string(), out = (d / "m.btfz").string();
    REQUIRE(btfz_cmd("train --input " + src + " --dicts 2 --tau 8 --max-iterations 1 --max-rounds 1 --out " + ens).rc == 0);
    Result r = btfz_cmd("compress " + src + " --ensemble " + ens + " --dicts 2 --out " + out);
    CHECK(r.rc == 1);
    CHECK(r.out.find("conflicts with --ensemble") != std::string::npos);
    r = btfz_cmd("compress " + src + " --ensemble " + ens + " --seed 3 --out " + out);
    CHECK(r.rc == 1);
    r = btfz_cmd("compress " + src + " --channels Y,Y --out " + out);
    CHECK(r.rc == 1);
    CHECK(r.out.find("given twice") != std::string::npos);
    CHECK(!fs::exists(out));
    // stderr is a file here, not a terminal: progress comes as whole lines, no carriage returns.
    r = btfz_cmd("compress " + src + " --dicts 2 --tau 8 --out " + out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find('\r') == std::string::npos);
    CHECK(r.out.find("4/4 patches") != std::string::npos);
    fs::remove_all(d);
}
