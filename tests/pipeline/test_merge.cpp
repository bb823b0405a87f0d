// pipeline::merge_ensembles and `btfz merge-ensembles`: the dictionaries of several ensembles in
// one, in order; parts that disagree are refused naming the part and what differs, with no file.
#include <catch2/catch.hpp>

#include <filesystem>

#include <unistd.h>

#include "../cli_run.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/pipeline/pipeline.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

const char* kLinear = R"({"writer":"test","parameters":{"log":0,"yuv":1,"normalize":1}})";
const char* kLog = R"({"writer":"test","parameters":{"log":1,"yuv":1,"normalize":1}})";

EnsembleSet make_set(uint32_t K, const Shape& s, uint64_t seed, uint32_t joint = 0, const char* json = kLinear) {
    EnsembleSet e;
    const char names[3] = {'Y', 'U', 'V'};
    for (int c = 0; c < 3; ++c) {
        EnsembleChannel ch;
        ch.name = names[c];
        ch.tau = 20 + c;
        ch.epsilon = 1e-5f;
        ch.ensemble = engine::random_orthonormal_ensemble(K, s, seed + 17 * c, joint);
        e.channels.push_back(ch);
    }
    e.training_json = json;
    return e;
}

}  // namespace

TEST_CASE("merge_ensembles: the parts' dictionaries in order, the working space recorded", "[merge]") {
    const Shape s{3, 3, 4, 5};
    for (uint32_t joint : {0u, 7u}) {
        INFO("joint rank " << joint);
        const EnsembleSet a = make_set(2, s, 1, joint), b = make_set(3, s, 99, joint);
        const EnsembleSet m = pipeline::merge_ensembles({a, b}, {"a.btfz", "b.btfz"});
        REQUIRE(m.channels.size() == 3);
        for (int c = 0; c < 3; ++c) {
            const Ensemble& e = m.channels[c].ensemble;
            CHECK(e.K == 5);
            CHECK(e.joint_rank == joint);
            CHECK(m.channels[c].tau == a.channels[c].tau);
            for (int j = 0; j < e.mode_count(); ++j)
                for (uint32_t k = 0; k < 5; ++k) {
                    const Ensemble& src = k < 2 ? a.channels[c].ensemble : b.channels[c].ensemble;
                    const uint32_t ks = k < 2 ? k : k - 2;
                    for (uint32_t r = 0; r < e.rows(j); ++r)
                        for (uint32_t t = 0; t < e.atoms(j); ++t) REQUIRE(e.at(j, k, r, t) == src.at(j, ks, r, t));
                }
        }
        const auto pre = io::ensemble_preprocess(m.training_json);
        REQUIRE(pre);
        CHECK_FALSE(pre->log);
        CHECK(pre->yuv);
        CHECK(m.training_json.find("\"first_dictionary\":2") != std::string::npos);
        CHECK(m.training_json.find("b.btfz") != std::string::npos);
    }
}

TEST_CASE("merge_ensembles: parts that disagree are refused naming what", "[merge]") {
    const Shape s{3, 3, 4, 5};
    const EnsembleSet a = make_set(2, s, 1);
    CHECK_THROWS_WITH(pipeline::merge_ensembles({a}, {"a"}), Catch::Contains("at least two"));
    CHECK_THROWS_WITH(pipeline::merge_ensembles({a, make_set(2, Shape{3, 3, 5, 4}, 2)}, {"a", "b"}),
                      Catch::Contains("b against a: channel Y: dictionaries of 3 x 3 x 5 x 4, not 3 x 3 x 4 x 5"));
    CHECK_THROWS_WITH(pipeline::merge_ensembles({a, make_set(2, s, 2, 7)}, {"a", "b"}),
                      Catch::Contains("joint rank 7, not 0"));
    CHECK_THROWS_WITH(pipeline::merge_ensembles({a, make_set(2, s, 2, 0, kLog)}, {"a", "b"}),
                      Catch::Contains("another working space (log, YUV, normalised, not linear, YUV, normalised)"));
    EnsembleSet two = make_set(2, s, 3);
    two.channels.pop_back();
    CHECK_THROWS_WITH(pipeline::merge_ensembles({a, two}, {"a", "b"}), Catch::Contains("2 channels, not 3"));
    CHECK_THROWS_WITH(pipeline::merge_ensembles({make_set(200, Shape{1, 1, 2, 2}, 4), make_set(57, Shape{1, 1, 2, 2}, 5)}),
                      Catch::Contains("257 dictionaries in all, at most 256"));
}

TEST_CASE("btfz merge-ensembles: a file with both parts, none on error", "[merge]") {
    const fs::path d = fs::temp_directory_path() / ("btfz_merge_" + std::to_string(getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const Shape s{2, 2, 3, 3};
    write_ensemble((d / "a.btfz").string(), make_set(1, s, 1));
    write_ensemble((d / "b.btfz").string(), make_set(2, s, 2));
    write_ensemble((d / "log.btfz").string(), make_set(2, s, 3, 0, kLog));
    const auto ok = btfz_cli::run_in(d, "merge-ensembles a.btfz b.btfz --out m.btfz --json");
    INFO(ok.out << ok.err);
    REQUIRE(ok.rc == 0);
    CHECK(ok.out.find("\"K\": 3") != std::string::npos);
    const EnsembleSet m = read_ensemble((d / "m.btfz").string());
    CHECK(m.channels[0].ensemble.K == 3);
    // Dictionaries are stored as fp16: the third dictionary is b's second, rounded.
    CHECK(m.channels[2].ensemble.at(0, 2, 1, 1) ==
          half_to_float(float_to_half(make_set(2, s, 2).channels[2].ensemble.at(0, 1, 1, 1))));
    const auto bad = btfz_cli::run_in(d, "merge-ensembles a.btfz log.btfz --out n.btfz");
    CHECK(bad.rc != 0);
    CHECK(bad.err.find("log.btfz against a.btfz") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "n.btfz"));
    const auto missing = btfz_cli::run_in(d, "merge-ensembles a.btfz nothere.btfz --out n.btfz");
    CHECK(missing.rc != 0);
    CHECK(missing.err.find("nothere.btfz: no such file") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "n.btfz"));
    fs::remove_all(d);
}
