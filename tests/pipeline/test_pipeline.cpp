// The pipelines as a library (issue 10): compress, train and compare called directly, without the
// command line: reports against the files they describe, parameters named on refusal, streaming.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "btfz/format.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/validate.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("btfz_pipeline_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

pipeline::CompressParams small_params() {
    pipeline::CompressParams p;
    p.default_ensemble = false;
    p.dicts = 2;
    p.tau = std::array<uint32_t, 3>{20, 6, 6};
    p.tile = {2, 3};  // several tile rows, edge tiles on both sides
    p.batch = 5;      // batches that straddle tile rows
    return p;
}

// The material's own joint dictionaries in the linear space at a budget of `latents` (issue 13/14 tests).
pipeline::CompressParams own_joint_params(std::array<uint32_t, 3> ranks, double latents) {
    pipeline::CompressParams p;
    p.log = false;
    p.joint_rank = ranks;
    p.budget_latents = latents;
    return p;
}

}  // namespace

TEST_CASE("pipeline compress: the report describes the file it streamed", "[pipeline]") {
    const auto d = scratch("compress");
    const std::string out = (d / "m.btfz").string();
    std::vector<std::string> notes;
    uint32_t last_done = 0;
    pipeline::CompressHooks hooks;
    hooks.note = [&](const std::string& s) { notes.push_back(s); };
    hooks.progress = [&](const engine::CompressProgress& pr) { last_done = pr.patches_done; };
    const auto r = pipeline::compress("synth:fabric,size=47,sampling=rings:2", out, small_params(), hooks);
    CHECK(r.streamed);
    CHECK(r.bytes == fs::file_size(out));
    CHECK(r.width == 47);
    CHECK(r.patches == 25);  // 5 x 5 patches of 10x10
    CHECK(last_done == 25);
    CHECK(!notes.empty());
    REQUIRE(r.channels.size() == 3);
    const Material m = read_material(out);
    CHECK(m.patch_count() == 25);
    for (size_t c = 0; c < 3; ++c) {
        CHECK(m.channels[c].locations.size() == r.channels[c].coefficients);
        CHECK(r.channels[c].coefficients == 25ull * (c == 0 ? 20 : 6));  // no early stop at epsilon 1e-5
        CHECK(r.channels[c].snr_db > 0);
    }
    CHECK(validate_file(out).valid());
    // JSON report: the same numbers.
    const std::string j = r.json();
    CHECK(j.find("\"bytes\": " + std::to_string(r.bytes) + ",") != std::string::npos);
    CHECK(j.find("\"streamed\": true") != std::string::npos);
}

TEST_CASE("pipeline compress: the other way of counting the dictionaries is exact", "[pipeline]") {
    // Train a tiny ensemble, compress embedded and linked: each report's figure for the other way
    // must be the other file's real size (the streamed file's size is computed, not written twice).
    const auto d = scratch("count");
    const std::string ens = (d / "e.btfz").string();
    pipeline::TrainParams tp;
    tp.inputs = {"synth:leather,size=20,sampling=rings:2"};
    tp.dicts = 2;
    tp.tau = {16};
    tp.max_iterations = 1;
    tp.max_rounds = 1;
    tp.patch = {5, 5};
    const auto tr = pipeline::train(tp, ens);
    REQUIRE(tr.finished);
    REQUIRE(tr.channels.size() == 3);
    CHECK(!fs::exists(ens + ".ckpt"));
    pipeline::CompressParams p;
    p.ensemble = ens;
    p.patch = {5, 5};
    p.tau = std::array<uint32_t, 3>{12, 4, 4};
    const auto embedded = pipeline::compress("synth:stone,size=33,sampling=rings:2", (d / "a.btfz").string(), p);
    p.link_ensemble = true;
    const auto linked = pipeline::compress("synth:stone,size=33,sampling=rings:2", (d / "b.btfz").string(), p);
    CHECK(embedded.bytes == fs::file_size(d / "a.btfz"));
    CHECK(linked.bytes == fs::file_size(d / "b.btfz"));
    CHECK(embedded.bytes_without_dictionaries == linked.bytes);
    CHECK(linked.bytes_with_dictionaries == embedded.bytes);
    CHECK(embedded.ensemble_file_bytes == fs::file_size(ens));
}

TEST_CASE("pipeline compress: a budget is met and the file is written atomically", "[pipeline]") {
    const auto d = scratch("budget");
    auto p = small_params();
    p.tau.reset();
    p.budget_latents = 24;
    const auto r = pipeline::compress("synth:leather,size=30,sampling=rings:2", (d / "m.btfz").string(), p);
    CHECK(!r.streamed);
    CHECK(r.budgeted);
    CHECK(r.bytes <= r.budget_bytes);
    CHECK(r.budget_bytes == 24u * 2 * 30 * 30);
    CHECK(r.bytes == fs::file_size(d / "m.btfz"));
    // Nothing but the output (no temporaries).
    CHECK(std::distance(fs::directory_iterator(d), fs::directory_iterator()) == 1);
}

TEST_CASE("pipeline compress: the file at zstd level 19 holds more coefficients in the budget than at 6", "[pipeline]") {
    const auto d = scratch("zstd");
    auto p = small_params();
    p.tau.reset();
    p.budget_latents = 24;
    p.budget_tau_max = 1500;
    p.zstd_level = 6;
    const std::string src = "synth:stone,size=40,sampling=rings:2";
    const auto r6 = pipeline::compress(src, (d / "z6.btfz").string(), p);
    p.zstd_level = 19;  // the default
    CHECK(pipeline::CompressParams().zstd_level == 19);
    const auto r19 = pipeline::compress(src, (d / "z19.btfz").string(), p);
    INFO("level 6: " << r6.kept << " coefficients, " << r6.bytes << " bytes; level 19: " << r19.kept << ", "
                     << r19.bytes << " bytes");
    CHECK(r6.zstd_level == 6);
    CHECK(r6.final_files == 0);
    CHECK(r19.zstd_level == 19);
    CHECK(r19.final_files >= 1);
    CHECK(r19.search_kept == r6.kept);  // the same search at level 6 first
    CHECK(r19.kept > r6.kept);
    CHECK(r19.bytes <= r19.budget_bytes);
    CHECK(r19.bytes == fs::file_size(d / "z19.btfz"));
    CHECK(validate_file((d / "z19.btfz").string()).valid());
    // The level-19 file's streams begin with the level-6 file's: the same threshold, lowered.
    const Material m6 = read_material((d / "z6.btfz").string()), m19 = read_material((d / "z19.btfz").string());
    uint64_t n19 = 0;
    for (size_t c = 0; c < 3; ++c) {
        n19 += m19.channels[c].locations.size();
        for (size_t q = 0; q < m6.channels[c].counts.size(); ++q) CHECK(m19.channels[c].counts[q] >= m6.channels[c].counts[q]);
    }
    CHECK(n19 == r19.kept);
    CHECK(r19.json().find("\"zstd_level\": 19") != std::string::npos);
    fs::remove_all(d);
}

TEST_CASE("pipeline compress: a derived candidate cap that binds grows, and the file decodes better", "[pipeline]") {
    // Nearly every byte goes to Y (weights 1, 1e-4, 1e-4), coefficients cost about a byte (values at
    // d = 8), so the cap derived from 2.5 bytes a coefficient over three channels binds in every Y list.
    const auto d = scratch("cap");
    pipeline::CompressParams p;
    p.default_ensemble = false;
    p.joint_rank = std::array<uint32_t, 3>{16, 16, 16};  // cores of 10 x 10 x 16 = 1600
    p.log = false;
    p.budget_latents = 16;
    p.budget_weights = std::array<double, 3>{1, 1e-4, 1e-4};
    const std::string src = "synth:leather,size=20,sampling=rings:2";
    const auto grown = pipeline::compress(src, (d / "grown.btfz").string(), p);
    REQUIRE(grown.channels.size() == 3);
    const uint32_t derived = grown.channels[1].cap;  // U and V keep the derived cap
    CHECK(grown.channels[2].cap == derived);
    CHECK(grown.encodings == 2);                      // doubled once: 2 x derived > the core
    CHECK(2 * derived > 1600);
    CHECK(grown.channels[0].cap == 1600);
    CHECK(grown.tau_max == 1600);
    CHECK(grown.channels[0].tau > derived);           // Y now keeps more than the old cap
    CHECK(grown.bytes <= grown.budget_bytes);
    // The same budget with the derived cap given explicitly: one pass, every Y list kept whole.
    p.budget_tau_max = derived;
    const auto capped = pipeline::compress(src, (d / "capped.btfz").string(), p);
    CHECK(capped.encodings == 1);
    CHECK(capped.channels[0].cap == derived);
    CHECK(capped.lists_at_tau_max >= capped.patches);
    CHECK(capped.bytes <= capped.budget_bytes);
    INFO("Y error " << grown.channels[0].error << " / " << capped.channels[0].error << ", weighted "
                    << grown.weighted_error << " / " << capped.weighted_error);
    CHECK(grown.weighted_error < capped.weighted_error * 0.99);  // what the allocation minimises
    CHECK(grown.channels[0].error < capped.channels[0].error);
    fs::remove_all(d);
}

TEST_CASE("pipeline compress: budget_chroma moves bytes from Y to U and V at the same budget", "[pipeline]") {
    const auto d = scratch("chroma");
    auto p = small_params();
    p.tau.reset();
    p.budget_latents = 24;
    auto chroma_share = [&](double w, const char* name) {
        p.budget_chroma = w;
        const auto r = pipeline::compress("synth:leather,size=30,sampling=rings:2", (d / name).string(), p);
        CHECK(r.bytes <= r.budget_bytes);
        uint64_t y = 0, uv = 0;
        for (const auto& c : r.channels) (c.slot == 0 ? y : uv) += c.coefficients;
        REQUIRE(y > 0);
        CHECK(r.weights[1] / r.weights[0] == Approx(w * 4.2852197 / 3).epsilon(1e-6));
        return double(uv) / double(y + uv);
    };
    const double one = chroma_share(1, "w1.btfz"), four = chroma_share(4, "w4.btfz");
    CHECK(four > one * 1.2);
}

TEST_CASE("pipeline: bad parameters throw ParamError naming the parameter", "[pipeline]") {
    const auto d = scratch("params");
    const std::string out = (d / "x.btfz").string();
    struct Case {
        std::function<void(pipeline::CompressParams&)> set;
        const char* param;
        const char* says;      // what() (parameter names)
        const char* cli_says;  // cli_message() (flags)
    };
    const Case cases[] = {
        {[](auto& p) { p.tau = std::array<uint32_t, 3>{0, 1, 1}; }, "tau", "tau 0 must be 1..65535", "--tau 0 must be"},
        {[](auto& p) { p.dicts = 257; }, "dicts", "dicts 257 must be 1..256", "--dicts 257"},
        {[](auto& p) { p.budget_latents = 4; }, "tau", "tau and budget_latents are exclusive",
         "--tau and --budget-latents are exclusive"},
        {[](auto& p) { p.budget_weights = std::array<double, 3>{1, 1, 1}; }, "budget_weights",
         "budget_weights needs budget_latents or budget_bytes", "--budget-weights needs --budget-latents"},
        {[](auto& p) { p.budget_chroma = 2; }, "budget_chroma", "budget_chroma needs budget_latents",
         "--budget-chroma needs --budget-latents"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.budget_chroma = 0; }, "budget_chroma",
         "budget_chroma 0 must be a finite number > 0", "--budget-chroma 0 must be"},
        {[](auto& p) { p.budget_border = 1; }, "budget_border", "budget_border needs budget_latents",
         "--budget-border needs --budget-latents"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.budget_border = -1; }, "budget_border",
         "budget_border -1 must be a finite number >= 0", "--budget-border -1 must be"},
        {[](auto& p) { p.border_refit = 1; }, "border_refit", "border_refit needs budget_latents",
         "--border-refit needs --budget-latents"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.border_refit = -2; }, "border_refit",
         "border_refit -2 must be a finite number >= 0", "--border-refit -2 must be"},
        {[](auto& p) { p.border_refit_auto = true; }, "border_refit", "border_refit auto needs budget_latents",
         "--border-refit auto needs --budget-latents"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.border_refit_auto = true; p.border_refit = 2; },
         "border_refit", "border_refit is either a weight or auto", "--border-refit is either"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.seam_target = 0.1; }, "seam_target",
         "seam_target is for border_refit auto", "--seam-target is for --border-refit auto"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.border_refit_auto = true; p.seam_target = NAN; },
         "seam_target", "seam_target nan must be a finite number >= 0", "--seam-target nan must be"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.border_refit_auto = true; p.seam_pairs = 0; },
         "seam_pairs", "seam_pairs must be at least 1", "--seam-pairs must be at least 1"},
        {[](auto& p) { p.tau.reset(); p.budget_latents = 8; p.border_refit_auto = true; p.channels = "Y"; },
         "border_refit", "border_refit auto measures seams in RGB: it needs channels YUV", "--channels YUV"},
        {[](auto& p) { p.chroma_offset = 0.1; }, "chroma_offset", "chroma_offset is the ratio-chroma offset e",
         "--chroma-offset is the ratio-chroma offset e"},
        {[](auto& p) { p.ratio_chroma = true; p.chroma_offset = 0; }, "chroma_offset",
         "chroma_offset 0 must be a finite number > 0", "--chroma-offset 0 must be"},
        {[](auto& p) { p.ratio_chroma = true; p.chroma_offset = INFINITY; }, "chroma_offset",
         "chroma_offset inf must be a finite number > 0", "--chroma-offset inf must be"},
        {[](auto& p) { p.ratio_chroma = true; p.chroma_offset = 1e-300; }, "chroma_offset",
         "must be a finite number > 0", "--chroma-offset 1e-300 must be"},
        {[](auto& p) { p.ratio_chroma = true; p.chroma_offset = 0.1; p.ensemble = "some.btfz"; }, "chroma_offset",
         "ensemble fixes the working space", "--ensemble fixes the working space"},
        {[](auto& p) { p.patch = {0, 4}; }, "patch", "patch 0x4", "--patch 0x4"},
        {[](auto& p) { p.channels = "Y,Q"; }, "channels", "'Q' is not one of YUV", "--channels: 'Q'"},
        {[](auto& p) { p.epsilon = -1; }, "epsilon", "epsilon -1 must be >= 0", "--epsilon -1"},
        {[](auto& p) { p.link_ensemble = true; }, "link_ensemble", "link_ensemble needs ensemble",
         "--link-ensemble needs --ensemble"},
        {[](auto& p) { p.zstd_level = 23; }, "zstd_level", "zstd_level 23 must be 1..22", "--zstd-level 23"},
        {[](auto& p) { p.zstd_level = 0; }, "zstd_level", "zstd_level 0 must be 1..22", "--zstd-level 0"},
    };
    for (const auto& c : cases) {
        auto p = small_params();
        c.set(p);
        try {
            pipeline::compress("synth:leather,size=8,sampling=small", out, p);
            FAIL("no ParamError for " << c.param);
        } catch (const pipeline::ParamError& e) {
            INFO(e.what() << " | " << e.cli_message());
            CHECK(e.param() == c.param);
            CHECK(std::string(e.what()).find(c.says) != std::string::npos);
            CHECK(e.cli_message().find(c.cli_says) != std::string::npos);
        }
        CHECK(!fs::exists(out));
    }
    pipeline::TrainParams tp;
    tp.inputs = {"synth:leather,size=8,sampling=small"};
    tp.tau = {4};
    tp.perturb = 1.5;
    CHECK_THROWS_AS(pipeline::train(tp, out), pipeline::ParamError);
    tp.perturb = 0.02;
    tp.tau = {};
    CHECK_THROWS_WITH(pipeline::train(tp, out), Catch::Contains("tau is required"));
    CHECK(!fs::exists(out));
}

TEST_CASE("pipeline: value grammar shared by every front end", "[pipeline]") {
    CHECK(pipeline::parse_pair("patch", "10x12", 64) == std::array<uint32_t, 2>{10, 12});
    for (const char* bad : {"10", "x4", "4x", "0x4", "65x4", "4x4x", "-4x4", "4 x4", "99999999999x1"})
        CHECK_THROWS_AS(pipeline::parse_pair("patch", bad, 64), pipeline::ParamError);
    CHECK(pipeline::parse_taus("tau", "885,64,64", 3) == std::vector<uint32_t>{885, 64, 64});
    CHECK(pipeline::parse_taus("tau", "7", 3) == std::vector<uint32_t>{7, 7, 7});
    CHECK_THROWS_WITH(pipeline::parse_taus("tau", "1,2", 3), Catch::Contains("one per channel (3)"));
    CHECK_THROWS_WITH(pipeline::parse_taus("tau", "70000", 1), Catch::Contains("1..65535"));
    CHECK(pipeline::parse_channels("channels", "U,Y") == "UY");
    CHECK(pipeline::parse_channels("channels", "YUV") == "YUV");
    CHECK_THROWS_WITH(pipeline::parse_channels("channels", "Y,Y"), Catch::Contains("given twice"));
    CHECK(pipeline::parse_shape("shape", "10x10x151x151") == Shape{10, 10, 151, 151});
    for (const char* bad : {"10x10x151", "10x10x151x0", "4x4x4x4x4", "10x10x10000x10000", "ax1x1x1", "1x1x1x"})
        CHECK_THROWS_AS(pipeline::parse_shape("shape", bad), pipeline::ParamError);
    CHECK(pipeline::render_params("{budget_tau_max} and {tau}", true) == "--budget-tau-max and --tau");
    CHECK(pipeline::render_params("{budget_tau_max} and {tau}", false) == "budget_tau_max and tau");
}

TEST_CASE("pipeline compare: figures of a file against its source", "[pipeline]") {
    const auto d = scratch("compare");
    const std::string out = (d / "m.btfz").string();
    pipeline::compress("synth:stone,size=20,sampling=rings:2", out, small_params());
    pipeline::CompareParams cp;
    cp.engine.pairs = 5;
    const auto r = pipeline::compare("synth:stone,size=20,sampling=rings:2", out, cp);
    CHECK(r.file_bytes == fs::file_size(out));
    CHECK(r.result.pairs.size() == 5);
    CHECK(r.result.btfz.psnr_rgb > 5);
    CHECK(r.result.btfz.psnr_rgb < 80);
    CHECK(r.json().find("\"file_bytes\": " + std::to_string(r.file_bytes)) != std::string::npos);
    cp.baseline_latents = {4};
    CHECK_THROWS_AS(pipeline::compare("synth:stone,size=20,sampling=rings:2", out, cp), pipeline::ParamError);
    CHECK_THROWS_AS(pipeline::compare("synth:stone,size=20,sampling=rings:2", (d / "none.btfz").string(), {}), IoError);
}

TEST_CASE("pipeline: an ensemble trained with ratio chroma records it, and compress follows it", "[pipeline]") {
    const auto d = scratch("ratio_train");
    pipeline::TrainParams tp;
    tp.inputs = {"synth:leather,size=20,sampling=rings:2,seed=1"};
    tp.dicts = 2;
    tp.tau = {24, 6, 6};
    tp.max_iterations = 1;
    tp.max_rounds = 1;
    tp.log = false;
    tp.ratio_chroma = true;
    const std::string ens = (d / "r.btfz").string();
    REQUIRE(pipeline::train(tp, ens).finished);
    CHECK(read_ensemble(ens).training_json.find("\"ratio_chroma\":1") != std::string::npos);
    pipeline::CompressParams p;
    p.ensemble = ens;
    p.tau = std::array<uint32_t, 3>{20, 4, 4};
    const std::string out = (d / "m.btfz").string();
    pipeline::compress("synth:leather,size=20,sampling=rings:2,seed=7", out, p);
    CHECK(read_material(out).pre.ratio_chroma);
    CHECK(!read_material(out).pre.log);  // the ensemble's pre-processing, followed
    // Asked explicitly, the working space can differ from the ensemble's.
    p.ratio_chroma = false;
    pipeline::compress("synth:leather,size=20,sampling=rings:2,seed=7", out, p);
    CHECK(!read_material(out).pre.ratio_chroma);
    tp.yuv = false;
    CHECK_THROWS_AS(pipeline::train(tp, (d / "x.btfz").string()), pipeline::ParamError);
    CHECK(!fs::exists(d / "x.btfz"));
}

TEST_CASE("pipeline compress: chroma_offset is the file's ratio-chroma offset, and its files decode", "[pipeline]") {
    const auto d = scratch("chroma_offset");
    const std::string src = "synth:fabric,size=30,sampling=rings:2,seed=7";
    auto p = own_joint_params({48, 16, 16}, 16);
    p.ratio_chroma = true;
    auto measure = [&](const char* name) {
        const std::string out = (d / name).string();
        pipeline::compress(src, out, p);
        const Material m = read_material(out);
        pipeline::CompareParams cp;  // every pair
        return std::make_pair(m.pre.log_epsilon, pipeline::compare(src, out, cp).result.btfz.psnr_rgb);
    };
    const auto [e_default, psnr_default] = measure("e_default.btfz");
    CHECK(e_default == 1e-5f);
    p.chroma_offset = 0.1;
    const auto [e_big, psnr_big] = measure("e_big.btfz");
    CHECK(e_big == 0.1f);
    // Decoded with the offset the encoder used (a reader that took another e would tint every
    // texel), and on fabric, whose red threads' ratios step with every shadow, better at the same
    // budget: 34.9 against 32.3 dB when written.
    INFO("psnr at e = 1e-5: " << psnr_default << " dB, at e = 0.1: " << psnr_big << " dB");
    CHECK(psnr_big > psnr_default + 1);
}

TEST_CASE("pipeline compress: not normalised, epsilon is scaled by the mean per-pair variance", "[pipeline]") {
    // A dark material in the linear space: its variance is far below 1, so 1e-5 taken as given would
    // stop the chroma lists long before the budget does.
    const auto d = scratch("epsilon");
    const std::string src = "synth:leather,size=30,sampling=rings:2,seed=7";
    auto p = own_joint_params({24, 16, 16}, 16);
    p.normalize = false;
    const std::string out = (d / "nn.btfz").string();
    pipeline::compress(src, out, p);
    const Material m = read_material(out);
    REQUIRE(!m.pre.normalize);
    io::PreprocessOptions opt;
    opt.log = false;
    const auto s = io::open_source(src);
    const Preprocess stats = io::compute_statistics(*s, opt);
    REQUIRE(!stats.stddev.empty());
    double var = 0;
    for (float x : stats.stddev) var += double(x) * x;
    var /= double(stats.stddev.size());
    CHECK(var < 0.05);  // so the scaled threshold is at least 20 times smaller
    for (const auto& c : m.channels) CHECK(c.epsilon == Approx(1e-5 * var).epsilon(1e-5));
    // Normalised: the threshold as given.
    p.normalize = true;
    pipeline::compress(src, out, p);
    for (const auto& c : read_material(out).channels) CHECK(c.epsilon == Approx(1e-5).epsilon(1e-6));
    fs::remove_all(d);
}

TEST_CASE("pipeline compress: border_refit lowers the seam score within the same budget", "[pipeline]") {
    // Issue 14's border-aware values on brushed metal (streaks that a patch basis cuts at its border),
    // the material's own joint dictionaries, 8 latents.
    const auto d = scratch("refit");
    const std::string src = "synth:brushed_metal,size=40,sampling=rings:2,seed=7";
    auto p = own_joint_params({32, 8, 8}, 8);
    pipeline::CompareParams cp;
    cp.engine.pairs = 20;
    auto run = [&](double B, const std::string& name) {
        p.border_refit = B;
        const std::string out = (d / name).string();
        const auto r = pipeline::compress(src, out, p);
        CHECK(r.bytes <= r.budget_bytes);
        CHECK(r.bytes == fs::file_size(out));
        CHECK(validate_file(out).valid());
        const Material m = read_material(out);
        CHECK((m.settings.find("\"border_refit\": 3") != std::string::npos) == (B == 3));
        return pipeline::compare(src, out, cp).result.btfz;
    };
    const auto plain = run(0, "plain.btfz"), refit = run(3, "refit.btfz");
    INFO("seam score " << plain.seam_score << " -> " << refit.seam_score << ", PSNR " << plain.psnr_rgb << " -> "
                       << refit.psnr_rgb);
    CHECK(plain.seam_score > 0.03);  // seams to remove
    CHECK(refit.seam_score < plain.seam_score - 0.01);
    CHECK(std::fabs(refit.seam_score) < plain.seam_score);
    CHECK(refit.psnr_rgb > plain.psnr_rgb - 1.0);  // the unweighted error grows, but little
    // The refitted pool's whole file is just over the budget here: the final level's search still
    // fills the budget (engine/budget.cpp's Illinois weights; without them it kept 95.6%).
    p.joint_rank = std::array<uint32_t, 3>{48, 12, 12};
    p.budget_latents = 16;
    p.border_refit = 3;
    const auto r = pipeline::compress("synth:brushed_metal,size=60,sampling=rings:2,seed=7", (d / "fill.btfz").string(), p);
    CHECK(r.bytes <= r.budget_bytes);
    CHECK(double(r.bytes) > 0.995 * double(r.budget_bytes));
    fs::remove_all(d);
}

TEST_CASE("pipeline compress: border_refit auto keeps the weight its seam scores choose", "[pipeline]") {
    const auto d = scratch("refit_auto");
    const std::string src = "synth:brushed_metal,size=40,sampling=rings:2,seed=7";
    auto p = own_joint_params({32, 8, 8}, 8);
    p.border_refit_auto = true;
    p.seam_pairs = 30;
    p.seam_target = 0.02;
    const std::string out = (d / "auto.btfz").string();
    const auto r = pipeline::compress(src, out, p);
    REQUIRE(r.refit_trials.size() >= 2);
    std::string tried;
    for (const auto& t : r.refit_trials) tried += " " + std::to_string(t.border_refit) + ":" + std::to_string(t.seam_score);
    INFO("weight:seam score" << tried << "; kept " << r.border_refit);
    // The plain file first; it misses the target, so the weights follow 1, 2, 4, ... up to the first
    // that meets it, then its midpoint with the last that missed.
    CHECK(r.refit_trials[0].border_refit == 0);
    CHECK(r.refit_trials[0].seam_score > p.seam_target);
    double below = 0;
    const double ladder[] = {1, 2, 4, 8, 16};
    size_t i = 1;
    for (; i < r.refit_trials.size() && i <= 5; ++i) {
        CHECK(r.refit_trials[i].border_refit == ladder[i - 1]);
        if (r.refit_trials[i].seam_score <= p.seam_target) break;
        below = ladder[i - 1];
    }
    if (i < r.refit_trials.size()) {
        REQUIRE(i + 2 == r.refit_trials.size());
        CHECK(r.refit_trials[i + 1].border_refit == 0.5 * (below + ladder[i - 1]));
    } else {
        CHECK(r.refit_trials.size() == 6);  // none met the target
    }
    // The kept weight: the best PSNR within the target, else the lowest score.
    const pipeline::CompressReport::RefitTrial* want = nullptr;
    for (const auto& t : r.refit_trials)
        if (t.seam_score <= p.seam_target && (!want || t.psnr_rgb > want->psnr_rgb)) want = &t;
    if (!want)
        for (const auto& t : r.refit_trials)
            if (!want || t.seam_score < want->seam_score) want = &t;
    CHECK(r.border_refit == want->border_refit);
    CHECK(r.border_refit > 0);
    CHECK(r.bytes == want->bytes);
    CHECK(r.bytes <= r.budget_bytes);
    CHECK(validate_file(out).valid());
    // The trial's figures are btfz compare's over the same pairs (seed 1).
    pipeline::CompareParams cp;
    cp.engine.pairs = p.seam_pairs;
    const auto q = pipeline::compare(src, out, cp).result.btfz;
    CHECK(q.seam_score == Approx(want->seam_score).margin(1e-9));
    CHECK(q.psnr_rgb == Approx(want->psnr_rgb).margin(1e-9));
    CHECK(q.seam_score < r.refit_trials[0].seam_score - 0.01);
    const Material m = read_material(out);
    CHECK(m.settings.find("\"border_refit_auto\": {\"seam_target\": 0.02, \"seam_pairs\": 30}") != std::string::npos);
    std::ostringstream b;
    b << "\"border_refit\": " << r.border_refit << ",";
    CHECK(m.settings.find(b.str()) != std::string::npos);
    // A target the plain file meets: nothing is refitted.
    p.seam_target = 10;
    const auto plain = pipeline::compress(src, out, p);
    CHECK(plain.refit_trials.size() == 1);
    CHECK(plain.border_refit == 0);
    CHECK(plain.refit_trials[0].seam_score == Approx(r.refit_trials[0].seam_score).margin(1e-9));
    CHECK(read_material(out).settings.find("\"border_refit\": ") == std::string::npos);
    fs::remove_all(d);
}
