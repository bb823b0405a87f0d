// btfz train from the command line: bad input fails with a message and leaves no output file;
// an interrupted run (SIGINT) resumes to the same dictionaries as an uninterrupted one.
#include <catch2/catch.hpp>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "btfz/format.hpp"

namespace {

const std::string kBin = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";

bool exists(const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
}

int run(const std::string& args) {
    const int r = std::system((kBin + " " + args + " 2>/dev/null").c_str());
    return WIFEXITED(r) ? WEXITSTATUS(r) : -1;
}

}  // namespace

TEST_CASE("btfz train rejects bad input without writing output", "[train][cli]") {
    if (!exists(kBin)) {
        WARN("btfz binary not built (" << kBin << "); skipped");
        return;
    }
    const std::string dir = std::string(BTFZ_BINARY_DIR) + "/test_train_cli_" + std::to_string(getpid());
    ::mkdir(dir.c_str(), 0755);
    const std::string out = dir + "/e.btfz";
    const std::string src = "--input synth:leather,size=10,sampling=small";
    CHECK(run("train " + src + " --tau 4 --dicts 257 --out " + out) != 0);
    CHECK(run("train " + src + " --tau 99999999 --out " + out) != 0);
    CHECK(run("train --tau 4 --out " + out) != 0);
    CHECK(run("train --input " + dir + "/missing.btf --tau 4 --out " + out) != 0);
    CHECK(run("train " + src + " --tau 4 --channels Y,Q --out " + out) != 0);
    CHECK(run("train " + src + " --tau 4 --error-scale mean --out " + out) != 0);
    CHECK_FALSE(exists(out));
    CHECK_FALSE(exists(out + ".ckpt"));

    // A tiny successful run writes a readable ensemble with the requested channels and metadata.
    REQUIRE(run("train " + src + " --patch 2x2 --tau 4 --dicts 2 --channels U,V --max-iterations 2 --max-rounds 2 --error-scale per-element --out " + out) == 0);
    auto set = btfz::read_ensemble(out);
    REQUIRE(set.channels.size() == 2);
    CHECK(set.channels[0].name == 'U');
    CHECK(set.channels[1].ensemble.K == 2);
    CHECK(set.training_json.find("\"per_round\"") != std::string::npos);
    CHECK(set.training_json.find("\"error_scale\":\"per_element\"") != std::string::npos);
    CHECK_FALSE(exists(out + ".ckpt"));
    std::system(("rm -rf " + dir).c_str());
}

TEST_CASE("btfz train interrupted by SIGINT resumes to the uninterrupted result", "[train][cli][resume]") {
    if (!exists(kBin) || std::system("command -v timeout >/dev/null 2>&1") != 0) {
        WARN("btfz binary or timeout(1) missing; skipped");
        return;
    }
    const std::string dir = std::string(BTFZ_BINARY_DIR) + "/test_train_cli_r_" + std::to_string(getpid());
    ::mkdir(dir.c_str(), 0755);
    const std::string args = "train --input synth:leather,size=20,sampling=small --patch 5x5 --tau 16 --dicts 2 "
                             "--channels Y,V --max-iterations 12 --max-rounds 3 --batch 2 --dict-tol 0";
    REQUIRE(run(args + " --out " + dir + "/full.btfz") == 0);
    const int rc = std::system(("timeout --preserve-status -s INT 1.5 " + kBin + " " + args + " --out " + dir + "/r.btfz 2>/dev/null").c_str());
    const int code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    if (code == 0) {
        WARN("the run finished before the interrupt; resume not exercised");
    } else {
        CHECK(code == 130);
        CHECK_FALSE(exists(dir + "/r.btfz"));
        REQUIRE(exists(dir + "/r.btfz.ckpt"));
        REQUIRE(run(args + " --out " + dir + "/r.btfz --resume " + dir + "/r.btfz.ckpt") == 0);
    }
    auto a = btfz::read_ensemble(dir + "/full.btfz"), b = btfz::read_ensemble(dir + "/r.btfz");
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c)
        for (int j = 0; j < 4; ++j) CHECK(a.channels[c].ensemble.mode[j] == b.channels[c].ensemble.mode[j]);
    std::system(("rm -rf " + dir).c_str());
}

TEST_CASE("train --json prints only the report on stdout", "[train][cli]") {
    if (!exists(kBin)) {
        WARN("btfz binary not built (" << kBin << "); skipped");
        return;
    }
    const std::string dir = std::string(BTFZ_BINARY_DIR) + "/test_train_json_" + std::to_string(getpid());
    ::mkdir(dir.c_str(), 0755);
    const std::string out = dir + "/e.btfz", json = dir + "/r.json";
    REQUIRE(run("train --input synth:leather,size=10,sampling=small --patch 2x2 --tau 4 --dicts 2 --channels U "
                "--max-iterations 1 --max-rounds 1 --json --out " + out + " > " + json) == 0);
    std::ifstream f(json);
    const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    INFO(text);
    CHECK(text.rfind("{", 0) == 0);
    CHECK(text.find("\"finished\": true") != std::string::npos);
    CHECK(text.find("\"file\": \"" + out + "\"") != std::string::npos);
    CHECK(text.find("{\"name\": \"U\", \"rounds\": 1") != std::string::npos);
    CHECK(text.find("wrote") == std::string::npos);  // the status line goes to stderr
}
