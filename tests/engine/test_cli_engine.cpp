// The engine's subcommands end to end through the btfz binary: compress, render, devices, bench.
// Bad input must give a message naming what is wrong, a non-zero exit and no output file.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.hpp"
#include "btfz/format.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

using btfz_cli::kBtfz;
using btfz_cli::Run;
using btfz_cli::slurp;

Run run(const std::string& args) { return btfz_cli::run_merged("cli_engine", args); }
fs::path scratch(const char* name) { return btfz_cli::scratch("btfz_cli_", name); }
size_t files_in(const fs::path& d) {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(d)) n += e.is_regular_file();
    return n;
}
}  // namespace

TEST_CASE("cli: compress, info and render a synthetic material") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("compress");
    const std::string out = (d / "m.btfz").string();
    Run r = run("compress synth:stone,size=12x9,sampling=small --dicts 2 --tau 50,20,20 --patch 6x3 --quiet --out " + out);
    INFO(r.out);
    REQUIRE(r.rc == 0);
    const Material m = read_material(out);
    CHECK(m.width == 12);
    CHECK(m.height == 9);
    CHECK(m.patch_count() == 2 * 3);
    REQUIRE(m.channels.size() == 3);
    CHECK(m.channels[0].tau == 50);
    CHECK(m.channels[1].tau == 20);
    for (const auto& c : m.channels)
        for (uint16_t n : c.counts) CHECK(n <= c.tau);
    r = run("render " + out + " --light 2 --view 3 --compare synth:stone,size=12x9,sampling=small --json --out " +
            (d / "r.exr").string());
    INFO(r.out);
    CHECK(r.rc == 0);
    CHECK(r.out.find("\"snr_db\"") != std::string::npos);
    r = run("render " + out + " --light-dir 30,45 --view-dir 0,0 --out " + (d / "i.exr").string());
    CHECK(r.rc == 0);
    CHECK(fs::exists(d / "i.exr"));
}

TEST_CASE("cli: compress refuses bad input without leaving a file") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("bad");
    const std::string out = " --quiet --out " + (d / "x.btfz").string();
    struct Bad { std::string args; std::string says; };
    const Bad cases[] = {
        {"compress /no/such/file.btf" + out, "/no/such/file.btf"},
        {"compress synth:plastic" + out, "plastic"},
        {"compress synth:leather,size=8,colour=3" + out, "colour"},
        {"compress synth:leather,size=8,sampling=small --tau 0" + out, "--tau 0"},
        {"compress synth:leather,size=8,sampling=small --dicts 300" + out, "--dicts 300"},
        {"compress synth:leather,size=8,sampling=small --epsilon -1" + out, "--epsilon"},
        {"compress synth:leather,size=8,sampling=small --channels Y,Q" + out, "'Q'"},
        {"compress synth:leather,size=8,sampling=ubo2014 --patch 40x40" + out, "2^24"},
        {"compress synth:leather,size=8,sampling=small --patch 0x4" + out, "--patch"},
        {"compress synth:leather,size=8,sampling=small --frobnicate 1" + out, "--frobnicate"},
        {"compress synth:leather,size=8,sampling=small --ensemble /no/ens.btfz" + out, "/no/ens.btfz"},
        {"compress synth:leather,size=8,sampling=small --device nosuchgpu" + out, "nosuchgpu"},
        {"compress synth:leather,size=8,sampling=small --tile 4x0" + out, "--tile"},
        {"compress synth:leather,size=8,sampling=small --tau 1,2" + out, "--tau"},
    };
    for (const auto& b : cases) {
        const Run r = run(b.args);
        INFO(b.args << "\n" << r.out);
        CHECK(r.rc != 0);
        CHECK(r.out.find(b.says) != std::string::npos);
        CHECK(files_in(d) == 0);
    }
}

TEST_CASE("cli: render refuses bad input") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("render_bad");
    const std::string m = (d / "m.btfz").string();
    REQUIRE(run("compress synth:leather,size=6,sampling=small --dicts 1 --tau 10 --quiet --out " + m).rc == 0);
    const std::string out = " --out " + (d / "r.exr").string();
    CHECK(run("render " + m + " --light 99 --view 0" + out).out.find("--light 99") != std::string::npos);
    CHECK(run("render " + m + " --light-dir 95,0 --view-dir 0,0" + out).out.find("--light-dir") != std::string::npos);
    CHECK(run("render " + m + " --light 0 --view 0 --light-dir 1,1" + out).rc == 1);
    CHECK(run("render " + (d / "none.btfz").string() + " --light 0 --view 0" + out).rc == 2);
    CHECK(!fs::exists(d / "r.exr"));
}

TEST_CASE("cli: devices and bench projection report the device and ratios as JSON") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    Run r = run("devices --json");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("\"max_storage_buffer_range\"") != std::string::npos);
    CHECK(r.out.find("\"selector\": \"native\"") != std::string::npos);
    CHECK(r.out.find("\"gemm_gflops\"") != std::string::npos);
    r = run("bench projection --shape 4x4x12x12 --dicts 2 --json");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    for (const char* key : {"\"native\": {", "\"vulkan\": {", "\"device\"", "\"projection_gflops\"",
                            "\"gemm_gflops\"", "\"ratio\"", "\"native_over_vulkan\""})
        CHECK(r.out.find(key) != std::string::npos);
    r = run("bench projection --shape 4x4x12x12 --dicts 2 --no-vulkan --json");
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("\"vulkan\"") == std::string::npos);
    r = run("bench train --shape 4x4x6x6 --dicts 2 --tau 4 --points 2 --json");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    for (const char* key : {"\"native\": {", "\"vulkan\": {", "\"seconds_per_point_iteration_soft\"",
                            "\"native_speedup_soft\""})
        CHECK(r.out.find(key) != std::string::npos);
    CHECK(run("bench projection --shape 4x4x12x12 --device no-such-gpu").rc == 4);
    r = run("bench encode --shape 4x4x12x12 --dicts 2 --tau 8 --points 2 --json");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    for (const char* key : {"\"device\"", "\"points_per_s\"", "\"vulkan_points_per_s\"", "\"reference_points_per_s\""})
        CHECK(r.out.find(key) != std::string::npos);
}
