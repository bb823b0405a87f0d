// Within a beta round the annealing objective (free energy) does not increase beyond rounding.
#include <catch2/catch.hpp>
#include <cstdio>

#include "train/train_fixture.hpp"

using namespace btfz;

TEST_CASE("objective is non-increasing within a beta round", "[train][objective]") {
    const Shape s{3, 4, 5, 5};
    const uint32_t K = 4, tau = 12;
    // Noisy data with more structure than tau can hold, so rounds run several iterations.
    auto pl = test::planted(K, s, 80, 20, 0.2, 31);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = K;
    p.tau = tau;
    p.seed = 9;
    p.batch = 32;
    p.max_rounds = 8;
    auto be = engine::make_reference_train_backend();
    auto st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    uint32_t checked = 0;
    double worst = 0;
    for (const auto& r : st.rounds)
        for (size_t i = 1; i < r.objective.size(); ++i) {
            const double rise = (r.objective[i] - r.objective[i - 1]) / std::fabs(r.objective[i - 1]);
            worst = std::max(worst, rise);
            INFO("beta " << r.beta << " iteration " << i << ": " << r.objective[i - 1] << " -> " << r.objective[i]);
            CHECK(rise <= 1e-9);
            ++checked;
        }
    std::printf("objective: %u steps checked, worst relative rise %.3g\n", checked, worst);
    CHECK(checked >= 5);
}
