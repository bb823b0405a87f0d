// btfz train under mpirun (issue 12): -np 1, 2 and 3 give the single-process result bit for bit
// (dictionaries as exact float32 in the checkpoint, fp16 in the ensemble, every statistic of the
// training JSON; only the recorded seconds differ); a run whose rank is killed stops with an error
// and no output, and its checkpoint resumes under another N to the same result; an exception on one
// rank aborts the job with a message naming the rank.
#include <catch2/catch.hpp>

#include <regex>

#include "btfz/engine/train.hpp"
#include "btfz/format.hpp"
#include "mpi_fixture.hpp"

using namespace mpitest;

namespace {

const std::string kArgs = "train --input synth:leather,size=20,sampling=small --patch 2x2 --tau 8 --dicts 3 "
                          "--channels Y,V --max-iterations 3 --max-rounds 2 --batch 2 --dict-tol 0 --quiet";

std::string without_seconds(const std::string& json) {
    return std::regex_replace(json, std::regex("\"seconds\":[^,}]*"), "\"seconds\":_");
}

// Everything the two checkpoints hold but the time spent.
void same_checkpoint(const std::string& a_path, const std::string& b_path) {
    const auto a = btfz::engine::read_train_checkpoint(a_path), b = btfz::engine::read_train_checkpoint(b_path);
    CHECK(a.params_json == b.params_json);
    CHECK(a.channel_names == b.channel_names);
    REQUIRE(a.states.size() == b.states.size());
    for (size_t c = 0; c < a.states.size(); ++c) {
        const auto &x = a.states[c], &y = b.states[c];
        for (int j = 0; j < 4; ++j) CHECK(x.ensemble.mode[j] == y.ensemble.mode[j]);  // float32, bit for bit
        CHECK(x.round == y.round);
        CHECK(x.iteration == y.iteration);
        CHECK(x.beta == y.beta);
        CHECK(x.done == y.done);
        CHECK(x.mass == y.mass);
        CHECK(x.hard == y.hard);
        CHECK(x.points == y.points);
        REQUIRE(x.rounds.size() == y.rounds.size());
        for (size_t r = 0; r < x.rounds.size(); ++r) {
            CHECK(x.rounds[r].beta == y.rounds[r].beta);
            CHECK(x.rounds[r].objective == y.rounds[r].objective);
            CHECK(x.rounds[r].mean_error == y.rounds[r].mean_error);
            CHECK(x.rounds[r].dict_change == y.rounds[r].dict_change);
            CHECK(x.rounds[r].binary == y.rounds[r].binary);
            CHECK(x.rounds[r].entropy == y.rounds[r].entropy);
            CHECK(x.rounds[r].confident == y.rounds[r].confident);
        }
    }
}

// with_json: also the training JSON but its seconds (its device names the thread count).
void same_ensemble(const std::string& a_path, const std::string& b_path, bool with_json = true) {
    const auto a = btfz::read_ensemble(a_path), b = btfz::read_ensemble(b_path);
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        CHECK(a.channels[c].name == b.channels[c].name);
        CHECK(a.channels[c].tau == b.channels[c].tau);
        for (int j = 0; j < 4; ++j) CHECK(a.channels[c].ensemble.mode[j] == b.channels[c].ensemble.mode[j]);
    }
    if (with_json) CHECK(without_seconds(a.training_json) == without_seconds(b.training_json));
}

}  // namespace

TEST_CASE("mpirun -np 1 2 3 btfz train write the single-process ensemble", "[mpi][train]") {
    const std::string why = skip_reason();
    if (!why.empty()) {
        WARN(why << "; skipped");
        return;
    }
    mpi_env();
    Dir d("train");
    REQUIRE(sh(cmd(0, kArgs + " --out " + (d / "p.btfz") + " --checkpoint " + (d / "p.ckpt"))) == 0);
    const auto ref = btfz::engine::read_train_checkpoint(d / "p.ckpt");
    REQUIRE(ref.states.size() == 2);
    CHECK(ref.states[0].done);
    CHECK(ref.states[0].points == 100);  // 20 x 20 texels in 2 x 2 patches
    for (int np : {1, 2, 3}) {
        INFO("np " << np);
        const std::string n = std::to_string(np);
        REQUIRE(sh(cmd(np, kArgs + " --out " + (d / ("n" + n + ".btfz")) + " --checkpoint " + (d / ("n" + n + ".ckpt"))),
                   d / ("n" + n + ".log")) == 0);
        same_checkpoint(d / "p.ckpt", d / ("n" + n + ".ckpt"));
        same_ensemble(d / "p.btfz", d / ("n" + n + ".btfz"));
        // Only rank 0 speaks: one "wrote" line.
        const std::string log = slurp(d / ("n" + n + ".log"));
        CHECK(log.find("wrote ") == log.rfind("wrote "));
        if (np > 1) CHECK(log.find("MPI: " + n + " ranks") != std::string::npos);
    }
    // Two threads per rank: the same sums (the native backend adds each dictionary's points in order).
    REQUIRE(sh(cmd(2, kArgs + " --out " + (d / "t2.btfz") + " --checkpoint " + (d / "t2.ckpt"), "BTFZ_THREADS=2")) == 0);
    same_checkpoint(d / "p.ckpt", d / "t2.ckpt");
    same_ensemble(d / "p.btfz", d / "t2.btfz", false);
}

TEST_CASE("a killed rank stops mpirun btfz train and its checkpoint resumes under another N", "[mpi][train][resume]") {
    const std::string why = skip_reason();
    if (!why.empty()) {
        WARN(why << "; skipped");
        return;
    }
    mpi_env();
    Dir d("kill");
    REQUIRE(sh(cmd(0, kArgs + " --out " + (d / "p.btfz") + " --checkpoint " + (d / "p.ckpt"))) == 0);
    // Rank 1 of 2 dies (SIGKILL) in the 4th combine: the first pass and 3 iterations of Y are done.
    const int rc = sh(cmd(2, kArgs + " --out " + (d / "k.btfz") + " --checkpoint " + (d / "k.ckpt"),
                          "BTFZ_MPI_TEST_DIE_RANK=1 BTFZ_MPI_TEST_DIE_ITERATION=3"),
                      d / "k.log");
    CHECK(rc != 0);
    const std::string log = slurp(d / "k.log");
    INFO(log);
    CHECK(log.find("rank 1") != std::string::npos);
    CHECK(log.find("signal 9") != std::string::npos);
    CHECK_FALSE(exists(d / "k.btfz"));
    REQUIRE(exists(d / "k.ckpt"));
    {
        const auto k = btfz::engine::read_train_checkpoint(d / "k.ckpt");
        REQUIRE(k.states.size() == 1);
        CHECK_FALSE(k.states[0].done);
        // The last checkpoint rank 0 finished: after iteration 2, or 1 when the kill beat its write.
        CHECK(k.states[0].rounds.front().iterations >= 1);
        CHECK(k.states[0].rounds.front().iterations <= 2);
    }
    // Resumed on 3 ranks and on one process: the uninterrupted result.
    REQUIRE(sh(cmd(3, kArgs + " --out " + (d / "r3.btfz") + " --resume " + (d / "k.ckpt") + " --checkpoint " +
                           (d / "r3.ckpt"))) == 0);
    same_checkpoint(d / "p.ckpt", d / "r3.ckpt");
    same_ensemble(d / "p.btfz", d / "r3.btfz");
    REQUIRE(sh(cmd(0, kArgs + " --out " + (d / "r0.btfz") + " --resume " + (d / "k.ckpt") + " --checkpoint " +
                           (d / "r0.ckpt"))) == 0);
    same_checkpoint(d / "p.ckpt", d / "r0.ckpt");
}

TEST_CASE("an error on one rank aborts mpirun btfz train with a message naming the rank", "[mpi][train]") {
    const std::string why = skip_reason();
    if (!why.empty()) {
        WARN(why << "; skipped");
        return;
    }
    mpi_env();
    Dir d("throw");
    const int rc = sh(cmd(3, kArgs + " --out " + (d / "t.btfz"),
                          "BTFZ_MPI_TEST_DIE_RANK=2 BTFZ_MPI_TEST_DIE_ITERATION=1 BTFZ_MPI_TEST_DIE_MODE=throw"),
                      d / "t.log");
    CHECK(rc != 0);
    const std::string log = slurp(d / "t.log");
    INFO(log);
    CHECK(log.find("rank 2 of 3: btfz train: BTFZ_MPI_TEST_DIE_RANK: an error on this rank at combine 1") !=
          std::string::npos);
    CHECK_FALSE(exists(d / "t.btfz"));

    // A bad value on every rank: the usage error once per rank, exit 1 like a single process.
    CHECK(sh(cmd(2, "train --input synth:leather,size=10,sampling=small --tau 4 --dicts 257 --out " + (d / "u.btfz")),
             d / "u.log") == 1);
    CHECK(slurp(d / "u.log").find("rank ") != std::string::npos);
    CHECK_FALSE(exists(d / "u.btfz"));
}

TEST_CASE("SIGUSR1 to mpirun stops every rank at the same iteration and the run resumes", "[mpi][train][resume]") {
    const std::string why = skip_reason();
    if (!why.empty() || std::system("command -v timeout >/dev/null 2>&1") != 0) {
        WARN(why << " (or timeout(1) missing); skipped");
        return;
    }
    mpi_env();
    Dir d("usr1");
    const std::string args = "train --input synth:leather,size=60,sampling=small --patch 5x5 --tau 16 --dicts 2 "
                             "--channels Y,V --max-iterations 12 --max-rounds 3 --batch 2 --dict-tol 0 --quiet";
    REQUIRE(sh(cmd(0, args + " --out " + (d / "p.btfz") + " --checkpoint " + (d / "p.ckpt"))) == 0);
    // mpirun forwards SIGUSR1 to the ranks; they agree (at the start of a pass) to stop.
    const int rc = sh("timeout --preserve-status -s USR1 1.5 " + cmd(2, args + " --out " + (d / "s.btfz")), d / "s.log");
    if (rc == 0) {
        WARN("the run finished before the signal; stop not exercised");
        return;
    }
    const std::string log = slurp(d / "s.log");
    INFO(log);
    CHECK(rc == 130);
    CHECK(log.find("interrupted: checkpoint") != std::string::npos);
    CHECK(log.find("interrupted: checkpoint") == log.rfind("interrupted: checkpoint"));  // rank 0 only
    CHECK_FALSE(exists(d / "s.btfz"));
    REQUIRE(exists(d / "s.btfz.ckpt"));
    REQUIRE(sh(cmd(3, args + " --out " + (d / "s.btfz") + " --resume " + (d / "s.btfz.ckpt") + " --checkpoint " +
                          (d / "r.ckpt"))) == 0);
    same_checkpoint(d / "p.ckpt", d / "r.ckpt");
    same_ensemble(d / "p.btfz", d / "s.btfz");
}
