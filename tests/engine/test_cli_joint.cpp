// The joint angular dictionary kind (spec 6.9, issue 13) through the command line: btfz train
// --joint-rank, btfz compress with a joint ensemble (fixed tau, a budget with --link-ensemble),
// btfz compress --joint-rank (the per-material K = 1 HOSVD), and the refusals naming --joint-rank.
#include <catch2/catch.hpp>

#include <regex>

#include "cli_run.hpp"

namespace fs = std::filesystem;
using btfz_cli::run_in;

namespace {

// The error per element of channel `c` in a compress report ("Y: tau ..., error E per element").
double channel_error(const std::string& report, char c) {
    const std::regex re(std::string("\\n\\s*") + c + ": tau [0-9]+, [0-9.]+ coefficients per patch, error ([0-9.e+-]+)");
    std::smatch m;
    REQUIRE(std::regex_search(report, m, re));
    return std::stod(m[1]);
}

}  // namespace

TEST_CASE("btfz train --joint-rank then compress follows the ensemble's kind (tau and budget)", "[cli][joint]") {
    const fs::path d = btfz_cli::scratch("btfz_cli_joint_", "train");
    const std::string src = "synth:leather,size=20", held = "synth:leather,size=20,seed=7";
    auto t = run_in(d, "train --input " + src + " --dicts 2 --tau 24 --max-points 12 --max-iterations 2 --max-rounds 2 "
                       "--joint-rank 12 --out ens.btfz --quiet");
    INFO(t.err);
    REQUIRE(t.rc == 0);
    CHECK(t.err.find("dictionaries Y joint rank 12, U joint rank 12, V joint rank 12") != std::string::npos);
    CHECK(t.err.find("native") != std::string::npos);
    auto info = run_in(d, "info ens.btfz");
    CHECK(info.out.find("dictionary kind: joint, rank 12") != std::string::npos);
    auto ij = run_in(d, "info ens.btfz --json");
    CHECK(ij.out.find("\"joint_rank\":12") != std::string::npos);  // the training JSON records it
    // Fixed tau: above the core size 10 x 10 x 12 it is capped there.
    auto c = run_in(d, "compress " + held + " --ensemble ens.btfz --tau 2000,16,16 --out m.btfz");
    INFO(c.err);
    REQUIRE(c.rc == 0);
    CHECK(c.out.find("Y: tau 1200") != std::string::npos);
    CHECK(run_in(d, "validate m.btfz").rc == 0);
    CHECK(run_in(d, "info m.btfz").out.find("joint, rank 12") != std::string::npos);
    // A budget with the ensemble named, not embedded: the file stays within it.
    auto b = run_in(d, "compress " + held + " --ensemble ens.btfz --link-ensemble --budget-bytes 12000 --out b.btfz");
    INFO(b.err);
    REQUIRE(b.rc == 0);
    CHECK(fs::file_size(d / "b.btfz") <= 12000);
    CHECK(fs::file_size(d / "b.btfz") > 9000);
    CHECK(run_in(d, "validate b.btfz").rc == 0);
    fs::remove_all(d);
}

TEST_CASE("btfz compress --joint-rank fits the material's own joint basis and refusals name --joint-rank", "[cli][joint]") {
    const fs::path d = btfz_cli::scratch("btfz_cli_joint_", "compress");
    const std::string src = "synth:brushed_metal,size=20,seed=7";
    auto j = run_in(d, "compress " + src + " --joint-rank 8 --tau 100,16,16 --out j.btfz");
    INFO(j.err);
    REQUIRE(j.rc == 0);
    CHECK(j.err.find("HOSVD") != std::string::npos);
    CHECK(run_in(d, "validate j.btfz").rc == 0);
    CHECK(run_in(d, "info j.btfz").out.find("K = 1") != std::string::npos);
    // Against one random orthonormal dictionary at the same counts: the fitted basis is far better.
    auto r = run_in(d, "compress " + src + " --dicts 1 --tau 100,16,16 --out r.btfz");
    REQUIRE(r.rc == 0);
    CHECK(channel_error(j.out, 'Y') * 3 < channel_error(r.out, 'Y'));
    // Refusals (exit 1, nothing written).
    for (const std::string& bad : {std::string("--joint-rank 4,4"), std::string("--joint-rank 100000"), std::string("--joint-rank 8,-1,0"),
                                   std::string("--joint-rank 4 --dicts 2"), std::string("--joint-rank 4 --ensemble j.btfz")}) {
        auto x = run_in(d, "compress " + src + " " + bad + " --out x.btfz");
        INFO(bad << ": " << x.err);
        CHECK(x.rc == 1);
        CHECK(x.err.find("--joint-rank") != std::string::npos);
        CHECK(!fs::exists(d / "x.btfz"));
    }
    auto t = run_in(d, "train --input " + src + " --dicts 1 --tau 10 --joint-rank 100000 --out x.btfz");
    CHECK(t.rc == 1);
    CHECK(t.err.find("--joint-rank 100000 for channel Y must be in 0..625") != std::string::npos);
    auto tt = run_in(d, "train --input " + src + " --dicts 1 --tau 500 --joint-rank 2 --out x.btfz");
    CHECK(tt.rc == 1);
    CHECK(tt.err.find("joint core size 200") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    fs::remove_all(d);
}

TEST_CASE("btfz train --joint-rank with Y joint of rank 128 and U V separable then compress with it (tau and budgets and linked)", "[cli][joint]") {
    const fs::path d = btfz_cli::scratch("btfz_cli_joint_", "mixed");
    const std::string src = "synth:brushed_metal,size=20", held = "synth:brushed_metal,size=20,seed=7";
    auto t = run_in(d, "train --input " + src + " --dicts 2 --tau 24 --max-points 8 --max-iterations 2 --max-rounds 2 "
                       "--joint-rank 128,0,0 --out ens.btfz --quiet");
    INFO(t.err);
    REQUIRE(t.rc == 0);
    CHECK(t.err.find("dictionaries Y joint rank 128, U separable, V separable") != std::string::npos);
    auto info = run_in(d, "info ens.btfz");
    CHECK(info.out.find("btfz 1.2 ensemble") != std::string::npos);
    CHECK(info.out.find("dictionary kind: mixed per channel: Y joint rank 128, U separable, V separable") != std::string::npos);
    auto ij = run_in(d, "info ens.btfz --json");
    CHECK(ij.out.find("\"kind\":\"mixed\",\"joint_rank\":[128,0,0]") != std::string::npos);  // training JSON
    CHECK(ij.out.find("\"dictionary_kind\": \"mixed\", \"joint_rank\": 128,") != std::string::npos);
    // DICJ for Y (2 K (100 + 100 + 625 x 128) bytes), DICT for U and V (2 K (100 + 100 + 625 + 625)).
    CHECK(ij.out.find("\"formula_bytes\": " + std::to_string(2 * 2 * (200 + 625 * 128))) != std::string::npos);
    CHECK(ij.out.find("\"formula_bytes\": " + std::to_string(2 * 2 * (200 + 1250))) != std::string::npos);
    CHECK(run_in(d, "validate ens.btfz").rc == 0);
    // Fixed tau: Y capped at its joint core 10 x 10 x 128, U and V keep theirs.
    auto c = run_in(d, "compress " + held + " --ensemble ens.btfz --tau 20000,16,16 --out m.btfz");
    INFO(c.err);
    REQUIRE(c.rc == 0);
    CHECK(c.out.find("Y: tau 12800") != std::string::npos);
    CHECK(c.out.find("U: tau 16") != std::string::npos);
    CHECK(run_in(d, "validate m.btfz").rc == 0);
    CHECK(run_in(d, "info m.btfz").out.find("mixed per channel: Y joint rank 128, U separable, V separable") != std::string::npos);
    // A budget, dictionaries embedded, and one with the ensemble linked.
    auto b = run_in(d, "compress " + held + " --ensemble ens.btfz --budget-bytes 400000 --out b.btfz");
    INFO(b.err);
    REQUIRE(b.rc == 0);
    CHECK(fs::file_size(d / "b.btfz") <= 400000);
    CHECK(run_in(d, "validate b.btfz").rc == 0);
    auto l = run_in(d, "compress " + held + " --ensemble ens.btfz --link-ensemble --budget-bytes 12000 --out l.btfz");
    INFO(l.err);
    REQUIRE(l.rc == 0);
    CHECK(fs::file_size(d / "l.btfz") <= 12000);
    CHECK(run_in(d, "validate l.btfz").rc == 0);
    CHECK(run_in(d, "info l.btfz").out.find("mixed per channel") != std::string::npos);
    // Per-material HOSVD with kinds per channel: Y joint of rank 8, U and V separable HOSVD.
    auto h = run_in(d, "compress " + held + " --joint-rank 8,0,0 --tau 100,16,16 --out h.btfz");
    INFO(h.err);
    REQUIRE(h.rc == 0);
    CHECK(h.err.find("channel U: fitting separable dictionaries") != std::string::npos);
    CHECK(run_in(d, "validate h.btfz").rc == 0);
    const std::string hi = run_in(d, "info h.btfz").out;
    CHECK(hi.find("mixed per channel: Y joint rank 8, U separable, V separable") != std::string::npos);
    CHECK(hi.find("K = 1") != std::string::npos);
    // Refusals per channel name --joint-rank.
    auto r = run_in(d, "train --input " + src + " --dicts 1 --tau 10 --joint-rank 4,0 --out x.btfz");
    CHECK(r.rc == 1);
    CHECK(r.err.find("--joint-rank") != std::string::npos);
    auto r2 = run_in(d, "train --input " + src + " --dicts 1 --tau 10 --joint-rank 4,0,700 --out x.btfz");
    CHECK(r2.rc == 1);
    CHECK(r2.err.find("--joint-rank 700 for channel V must be in 0..625") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    fs::remove_all(d);
}
