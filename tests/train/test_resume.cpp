// Interrupting training and resuming from the checkpoint file gives exactly the uninterrupted result.
#include <catch2/catch.hpp>
#include <cstdio>
#include <unistd.h>

#include "train/train_fixture.hpp"

using namespace btfz;

TEST_CASE("resume from a checkpoint equals an uninterrupted run", "[train][resume]") {
    const Shape s{4, 3, 5, 4};
    const uint32_t K = 3, tau = 6;
    auto pl = test::planted(K, s, 60, 10, 0.1, 41);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = K;
    p.tau = tau;
    p.seed = 2;
    p.batch = 16;
    auto be = engine::make_vulkan_train_backend(test::context());

    auto full = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, full));
    uint32_t total_iters = 0;
    for (auto& r : full.rounds) total_iters += r.iterations;
    REQUIRE(total_iters >= 4);

    // Interrupt: stop after the 3rd completed iteration, in the middle of the next one's batches.
    std::atomic<bool> stop{false};
    const std::string path = std::string(BTFZ_BINARY_DIR) + "/test_train_resume_" + std::to_string(getpid()) + ".ckpt";
    int checkpoints = 0, batches_after = 0;
    engine::TrainHooks hooks;
    hooks.stop = &stop;
    hooks.checkpoint = [&](const engine::TrainState& st) {
        engine::TrainCheckpoint c;
        c.params_json = engine::train_state_json(p, st);
        c.channel_names = {'Y'};
        c.states = {st};
        engine::write_train_checkpoint(path, c);
        ++checkpoints;
    };
    hooks.progress = [&](const engine::TrainProgress&) {
        if (checkpoints >= 3 && ++batches_after == 2) stop = true;
    };
    auto part = engine::initial_train_state(s, p);
    REQUIRE_FALSE(engine::train(data, p, *be, part, hooks));

    auto ck = engine::read_train_checkpoint(path);
    REQUIRE(ck.states.size() == 1);
    auto resumed = ck.states[0];
    REQUIRE(engine::train(data, p, *be, resumed));
    std::remove(path.c_str());

    CHECK(resumed.round == full.round);
    CHECK(resumed.beta == full.beta);
    REQUIRE(resumed.rounds.size() == full.rounds.size());
    for (size_t r = 0; r < full.rounds.size(); ++r) CHECK(resumed.rounds[r].objective == full.rounds[r].objective);
    for (int j = 0; j < 4; ++j) CHECK(resumed.ensemble.mode[j] == full.ensemble.mode[j]);  // bit for bit
}

TEST_CASE("bad training parameters are rejected with the parameter named", "[train][errors]") {
    const Shape s{2, 2, 3, 3};
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = 257;  // membership is one byte: 256 is the most
    p.tau = 4;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("K = 257"));
    p.K = 2;
    p.tau = 37;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("tau = 37"));
    p.tau = 0;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("tau = 0"));
    p.tau = 3;
    p.epsilon = -1;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("epsilon"));
    p.epsilon = 0;
    p.beta_start = -1;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("beta_start"));
    p.beta_start = 0;
    p.beta_scale = 0;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("beta_scale"));
    p.beta_scale = 1;
    p.perturb = 2;
    CHECK_THROWS_WITH(engine::initial_train_state(s, p), Catch::Contains("perturb"));
}

TEST_CASE("polar factor is the orthogonal Procrustes solution", "[train][polar]") {
    // Z = Q diag(d) V^T with known orthonormal Q, V: the polar factor is Q V^T.
    const uint32_t n = 7;
    auto e = engine::random_orthonormal_ensemble(2, Shape{n, n, n, n}, 77);
    std::vector<double> Z(n * n, 0.0), U;
    const double d[n] = {5, 3, 2, 1, 0.5, 0.1, 1e-3};
    for (uint32_t r = 0; r < n; ++r)
        for (uint32_t c = 0; c < n; ++c)
            for (uint32_t i = 0; i < n; ++i) Z[c * n + r] += e.at(0, 0, r, i) * d[i] * e.at(0, 1, c, i);
    std::vector<float> fallback(n * n, 0.f);
    REQUIRE(engine::polar_factor(Z.data(), n, fallback.data(), U));
    double err = 0;
    for (uint32_t r = 0; r < n; ++r)
        for (uint32_t c = 0; c < n; ++c) {
            double want = 0;
            for (uint32_t i = 0; i < n; ++i) want += e.at(0, 0, r, i) * e.at(0, 1, c, i);
            err = std::max(err, std::fabs(U[c * n + r] - want));
        }
    CHECK(err < 1e-6);
    // Rank deficient Z (one zero singular value): still orthonormal.
    std::vector<double> Z2(n * n, 0.0);
    for (uint32_t r = 0; r < n; ++r)
        for (uint32_t c = 0; c < n; ++c)
            for (uint32_t i = 0; i + 1 < n; ++i) Z2[c * n + r] += e.at(0, 0, r, i) * d[i] * e.at(0, 1, c, i);
    std::vector<float> prev(e.mode[1].begin(), e.mode[1].begin() + n * n);
    REQUIRE(engine::polar_factor(Z2.data(), n, prev.data(), U));
    double orth = 0;
    for (uint32_t a = 0; a < n; ++a)
        for (uint32_t b = 0; b < n; ++b) {
            double g = 0;
            for (uint32_t r = 0; r < n; ++r) g += U[a * n + r] * U[b * n + r];
            orth = std::max(orth, std::fabs(g - (a == b ? 1.0 : 0.0)));
        }
    CHECK(orth < 1e-9);
}
