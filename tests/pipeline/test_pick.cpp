// pipeline::compress_pick (pipeline/compress_pick.hpp): candidate ensembles of both kinds at one
// budget, the best decoded file kept, nothing else left behind.
#include <catch2/catch.hpp>

#include <filesystem>

#include <unistd.h>

#include "btfz/format.hpp"
#include "btfz/pipeline/compress_pick.hpp"
#include "btfz/pipeline/params.hpp"
#include "btfz/validate.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("btfz_pick_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

size_t entries(const fs::path& d) { return size_t(std::distance(fs::directory_iterator(d), fs::directory_iterator())); }

// A separable and a joint (rank 24) ensemble trained the same way on one small material.
void train_pair(const fs::path& d) {
    pipeline::TrainParams tp;
    tp.inputs = {"synth:brushed_metal,size=20,sampling=rings:2,seed=1"};
    tp.dicts = 2;
    tp.tau = {48, 12, 12};
    tp.max_iterations = 1;
    tp.max_rounds = 1;
    tp.log = false;
    REQUIRE(pipeline::train(tp, (d / "sep.btfz").string()).finished);
    tp.joint_rank = {24};
    REQUIRE(pipeline::train(tp, (d / "joint.btfz").string()).finished);
}

const char* kSource = "synth:brushed_metal,size=30,sampling=rings:2,seed=7";

}  // namespace

TEST_CASE("compress_pick keeps the candidate that decodes best, and only its file", "[pipeline][pick]") {
    const auto d = scratch("best");
    train_pair(d);
    pipeline::CompressParams p;
    p.budget_latents = 16;
    p.link_ensemble = true;
    pipeline::PickParams pick;
    pick.ensembles = {(d / "sep.btfz").string(), (d / "joint.btfz").string()};
    const std::string out = (d / "m.btfz").string();
    const auto r = pipeline::compress_pick(kSource, out, p, pick);
    REQUIRE(r.candidates.size() == 2);
    CHECK(r.candidates[0].joint_rank == 0);
    CHECK(r.candidates[1].joint_rank == 24);
    for (const auto& c : r.candidates) {
        CHECK(c.error.empty());
        CHECK(c.bytes > 0);
        CHECK(c.bytes <= 16u * 2 * 30 * 30);
    }
    const size_t other = 1 - r.picked;
    CHECK(r.candidates[r.picked].psnr_rgb >= r.candidates[other].psnr_rgb);
    // The kept file is the picked candidate's: its kind, its size, and compare gives its PSNR again.
    CHECK(fs::file_size(out) == r.candidates[r.picked].bytes);
    CHECK(r.report.bytes == r.candidates[r.picked].bytes);
    CHECK(validate_file(out).valid());
    const Material m = read_material(out);
    CHECK(m.channels[0].ensemble.joint_rank == r.candidates[r.picked].joint_rank);
    pipeline::CompareParams cp;
    cp.engine.pairs = pick.pairs;
    CHECK(pipeline::compare(kSource, out, cp).result.btfz.psnr_rgb == Approx(r.candidates[r.picked].psnr_rgb).epsilon(1e-9));
    // Two ensembles and the output, no temporaries.
    CHECK(entries(d) == 3);
    const std::string j = r.json();
    CHECK(j.find("\"picked\": " + std::to_string(r.picked)) != std::string::npos);
    CHECK(j.find("\"joint_rank\": 24") != std::string::npos);
}

TEST_CASE("compress_pick: refusals name the parameter and leave nothing", "[pipeline][pick]") {
    const auto d = scratch("refuse");
    train_pair(d);
    const std::string sep = (d / "sep.btfz").string(), joint = (d / "joint.btfz").string();
    const std::string out = (d / "m.btfz").string();
    pipeline::CompressParams p;
    p.budget_latents = 16;
    pipeline::PickParams pick;
    pick.ensembles = {sep};
    CHECK_THROWS_WITH(pipeline::compress_pick(kSource, out, p, pick), Catch::Contains("two or more"));
    pick.ensembles = {sep, (d / "missing.btfz").string()};
    CHECK_THROWS_WITH(pipeline::compress_pick(kSource, out, p, pick), Catch::Contains("missing.btfz: no such file"));
    pick.ensembles = {sep, joint};
    pipeline::CompressParams no_budget;
    no_budget.tau = std::array<uint32_t, 3>{8, 4, 4};
    try {
        pipeline::compress_pick(kSource, out, no_budget, pick);
        FAIL("no budget was accepted");
    } catch (const pipeline::ParamError& e) {
        CHECK(e.param() == "ensemble");
        CHECK(e.cli_message().find("--budget-latents") != std::string::npos);
    }
    // Embedded dictionaries larger than the budget: every candidate fails, the first failure is
    // thrown, and no file is left.
    pipeline::CompressParams tiny;
    tiny.budget_bytes = 4096;
    CHECK_THROWS(pipeline::compress_pick(kSource, out, tiny, pick));
    CHECK(entries(d) == 2);
}

TEST_CASE("compress_pick: a shared ensemble against the material's own dictionaries, both embedded", "[pipeline][pick]") {
    const auto d = scratch("own");
    train_pair(d);
    pipeline::CompressParams p;
    p.budget_latents = 64;  // room for 30 x 30 texels' own rank-24 bases (3 x 400 x 24 x 2 bytes) and more
    p.log = false;
    p.joint_rank = std::array<uint32_t, 3>{24, 8, 8};
    pipeline::PickParams pick;
    pick.ensembles = {(d / "joint.btfz").string(), pipeline::kOwnDictionaries};
    const std::string out = (d / "m.btfz").string();
    const auto r = pipeline::compress_pick(kSource, out, p, pick);
    REQUIRE(r.candidates.size() == 2);
    CHECK(r.candidates[0].ensemble == (d / "joint.btfz").string());
    CHECK(r.candidates[1].ensemble.empty());  // the own dictionaries
    CHECK(r.candidates[0].joint_rank == 24);
    CHECK(r.candidates[1].joint_rank == 24);
    for (const auto& c : r.candidates) {
        INFO(c.ensemble << ": " << c.error);
        CHECK(c.error.empty());
        CHECK(c.bytes <= 64u * 2 * 30 * 30);
    }
    CHECK(r.candidates[r.picked].psnr_rgb >= r.candidates[1 - r.picked].psnr_rgb);
    const Material m = read_material(out);  // embedded either way: it reads alone
    CHECK(m.channels[1].ensemble.joint_rank == (r.picked == 1 ? 8u : 24u));
    CHECK(entries(d) == 3);
    // 'own' needs the ranks, and every candidate must embed its dictionaries.
    p.joint_rank.reset();
    try {
        pipeline::compress_pick(kSource, out, p, pick);
        FAIL("'own' without joint_rank was accepted");
    } catch (const pipeline::ParamError& e) {
        CHECK(e.param() == "ensemble");
        CHECK(e.cli_message().find("--joint-rank") != std::string::npos);
    }
    p.joint_rank = std::array<uint32_t, 3>{24, 8, 8};
    p.link_ensemble = true;
    CHECK_THROWS_WITH(pipeline::compress_pick(kSource, out, p, pick), Catch::Contains("embedded"));
}

TEST_CASE("compress_pick with chroma tries both working spaces and keeps the better, recorded in the file",
          "[pipeline][pick]") {
    const auto d = scratch("chroma");
    pipeline::CompressParams p;
    p.budget_latents = 16;
    p.log = false;
    p.joint_rank = std::array<uint32_t, 3>{32, 32, 32};  // the material's own dictionaries, no ensemble
    pipeline::PickParams pick;
    p.normalize = true;  // normalised, where the two spaces differ most (not normalised: 40.15 and 40.57 dB)
    pick.chroma = true;
    const std::string out = (d / "m.btfz").string();
    const char* src = "synth:leather,size=40,sampling=rings:2,seed=7";
    const auto r = pipeline::compress_pick(src, out, p, pick);
    REQUIRE(r.candidates.size() == 2);
    CHECK(!r.candidates[0].ratio_chroma);
    CHECK(r.candidates[1].ratio_chroma);
    for (const auto& c : r.candidates) {
        CHECK(c.error.empty());
        CHECK(c.ensemble.empty());
        CHECK(c.joint_rank == 32);
        CHECK(c.bytes <= 16u * 2 * 40 * 40);
    }
    const auto& best = r.candidates[r.picked];
    CHECK(best.psnr_rgb >= r.candidates[1 - r.picked].psnr_rgb);
    const Material m = read_material(out);
    CHECK(m.pre.ratio_chroma == best.ratio_chroma);
    // On this leather the ratio space wins clearly (measured: 38.0 against 32.9 dB).
    CHECK(r.candidates[1].psnr_rgb > r.candidates[0].psnr_rgb + 2);
    CHECK(entries(d) == 1);
    CHECK(r.json().find("\"ratio_chroma\": true") != std::string::npos);
    // Without a budget the spaces cannot be compared at equal bytes.
    p.budget_latents.reset();
    p.tau = std::array<uint32_t, 3>{20, 4, 4};
    CHECK_THROWS_WITH(pipeline::compress_pick(src, (d / "x.btfz").string(), p, pick), Catch::Contains("budget"));
    CHECK(entries(d) == 1);
}

TEST_CASE("compress_pick with normalize tries the own dictionaries with and without the per-pair normalisation",
          "[pipeline][pick]") {
    const auto d = scratch("normalize");
    pipeline::CompressParams p;
    p.budget_latents = 16;
    p.log = false;
    p.joint_rank = std::array<uint32_t, 3>{32, 32, 32};
    pipeline::PickParams pick;
    pick.normalize = true;
    const std::string out = (d / "m.btfz").string();
    const char* src = "synth:leather,size=40,sampling=rings:2,seed=7";
    const auto r = pipeline::compress_pick(src, out, p, pick);
    REQUIRE(r.candidates.size() == 2);
    CHECK(r.candidates[0].normalized);
    CHECK(!r.candidates[1].normalized);
    for (const auto& c : r.candidates) {
        CHECK(c.error.empty());
        CHECK(c.bytes <= 16u * 2 * 40 * 40);
    }
    // Without the normalisation the coded squared error is linear RGB's, which PSNR measures
    // (measured: 40.15 against 37.90 dB).
    CHECK(r.candidates[1].psnr_rgb > r.candidates[0].psnr_rgb + 1);
    CHECK(r.picked == 1);
    CHECK(!read_material(out).pre.normalize);
    CHECK(entries(d) == 1);
    CHECK(r.json().find("\"normalize\": false") != std::string::npos);
    // An ensemble file keeps the normalisation it was trained with: one candidate for it, two for 'own'.
    train_pair(d);
    pick.ensembles = {(d / "joint.btfz").string(), pipeline::kOwnDictionaries};
    p.budget_latents = 64;
    p.joint_rank = std::array<uint32_t, 3>{24, 8, 8};
    const auto r2 = pipeline::compress_pick(kSource, out, p, pick);
    REQUIRE(r2.candidates.size() == 3);
    CHECK(r2.candidates[0].ensemble == (d / "joint.btfz").string());
    CHECK(r2.candidates[0].normalized);  // trained normalised (the default)
    CHECK(r2.candidates[1].ensemble.empty());
    CHECK(r2.candidates[1].normalized);
    CHECK(r2.candidates[2].ensemble.empty());
    CHECK(!r2.candidates[2].normalized);
    for (const auto& c : r2.candidates) {
        INFO(c.ensemble << ": " << c.error);
        CHECK(c.error.empty());
    }
    CHECK(read_material(out).pre.normalize == r2.candidates[r2.picked].normalized);
    // Choosing needs a budget, as every pick does.
    p.budget_latents.reset();
    p.tau = std::array<uint32_t, 3>{20, 4, 4};
    pick.ensembles.clear();
    try {
        pipeline::compress_pick(src, (d / "x.btfz").string(), p, pick);
        FAIL("normalize without a budget was accepted");
    } catch (const pipeline::ParamError& e) {
        CHECK(e.param() == "normalize");
    }
}

TEST_CASE("compress: the own dictionaries in the linear space with a budget default to no per-pair normalisation",
          "[pipeline][pick]") {
    const auto d = scratch("normalize_default");
    const std::string out = (d / "m.btfz").string();
    const char* src = "synth:brushed_metal,size=20,sampling=rings:2,seed=7";
    auto normalised = [&](const pipeline::CompressParams& p) {
        pipeline::compress(src, out, p);
        return read_material(out).pre.normalize;
    };
    pipeline::CompressParams p;
    p.budget_latents = 16;
    p.log = false;
    p.joint_rank = std::array<uint32_t, 3>{16, 16, 16};
    CHECK(!normalised(p));
    p.normalize = true;  // asked for: kept
    CHECK(normalised(p));
    p.normalize.reset();
    p.log = true;  // the log space: on, as before
    CHECK(normalised(p));
    p.log = false;
    p.budget_latents.reset();  // no budget (fixed tau, epsilon in the normalised space): on
    p.tau = std::array<uint32_t, 3>{20, 4, 4};
    CHECK(normalised(p));
}
