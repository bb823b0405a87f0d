// Planted recovery: data from K known random orthonormal ensembles with sparse coefficients and
// noise; Algorithm 1 recovers each planted dictionary (atom order and signs free) and assigns the
// points to the right one.
#include <catch2/catch.hpp>
#include <cstdio>

#include "train/train_fixture.hpp"

using namespace btfz;

TEST_CASE("planted ensemble is recovered (reference backend)", "[train][planted]") {
    const Shape s{4, 4, 6, 6};
    // Noise per element 0.01 and 0.1 (signal: 8 coefficients of |s| in [1, 5] over 576 elements,
    // so at 0.1 the noise holds ~2/3 of each point's energy).
    const double noise = GENERATE(0.01, 0.1);
    const uint32_t K = GENERATE(3u, 4u);
    const uint32_t nnz = 8;
    auto pl = test::planted(K, s, 40 * K, nnz, noise, 11);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.error_scale = engine::ErrorScale::total;  // explicit: the expectations below were set with it
    p.K = K;
    p.tau = nnz;
    p.seed = 5;
    p.batch = 40;
    auto be = engine::make_reference_train_backend();
    auto st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    double mean_ag = 0, min_ag = 0;
    auto perm = test::match(st.ensemble, pl.truth, &mean_ag, &min_ag);
    auto a = test::assign(st.ensemble, pl.X, nnz);
    uint32_t right = 0;
    for (size_t i = 0; i < a.size(); ++i) right += a[i] == perm[pl.dict[i]];
    uint32_t iters = 0;
    for (auto& r : st.rounds) iters += r.iterations;
    std::printf("planted recovery K=%u noise %.2f: rounds %zu iterations %u final beta %g agreement mean %.9f min %.9f "
                "assignments %u/%zu\n",
                K, noise, st.rounds.size(), iters, st.beta, mean_ag, min_ag, right, a.size());
    CHECK(min_ag > 0.99);
    CHECK(right >= 0.95 * a.size());
}
