// The annealing schedule (Algorithm 1's outer loop) is derived from the data: it splits a planted
// mixture within the same rounds whatever the size of a data point, and it makes an ensemble
// trained on a mix of presets specialise (memberships far from uniform).
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>

#include "btfz/engine/native.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

namespace {

// Round (1-based) at which every planted dictionary is in use, and the state.
uint32_t split_round(const Shape& s, engine::TrainState& st) {
    const uint32_t K = 3, per = 12;
    const uint32_t nnz = uint32_t(s.size() / 64);  // same signal per element at every size
    auto pl = test::planted(K, s, K * per, nnz, 0.05, 4);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.K = K;
    p.tau = nnz;
    p.seed = 9;
    p.batch = 36;
    p.max_iterations = 4;
    p.max_rounds = 16;
    auto be = engine::make_native_train_backend();
    st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    for (size_t r = 0; r < st.rounds.size(); ++r)
        if (engine::dictionaries_in_use(st.rounds[r], st.points) == K) return uint32_t(r + 1);
    return 0;
}

std::vector<float> patches(const std::string& spec, Shape* shape) {
    auto src = io::open_source(spec);
    const Preprocess pre = io::compute_statistics(*src, io::PreprocessOptions{});
    io::PatchStream ps(*src, pre, 4, 4);
    *shape = ps.shape();
    std::vector<float> X(uint64_t(ps.patch_count()) * shape->size());
    ps.read(0, ps.patch_count(), X.data(), nullptr, nullptr);
    return X;
}

}  // namespace

TEST_CASE("the schedule splits a planted mixture in the same rounds at 10x10x8x8 and 10x10x37x37", "[train][schedule]") {
    engine::TrainState small, large;
    const uint32_t rs = split_round({10, 10, 8, 8}, small);
    const uint32_t rl = split_round({10, 10, 37, 37}, large);
    std::printf("planted split: 10x10x8x8 at round %u (beta_start %g), 10x10x37x37 at round %u (beta_start %g)\n", rs,
                small.rounds[0].beta, rl, large.rounds[0].beta);
    REQUIRE(rs > 0);
    REQUIRE(rl > 0);
    // Same round (measured: 8 and 8); one round of slack for BLAS rounding on other processors.
    CHECK(std::abs(int(rs) - int(rl)) <= 1);
    // beta_start is in units of the data's error per element: about the same at both sizes.
    CHECK(large.rounds[0].beta == Approx(small.rounds[0].beta).epsilon(0.25));
}

TEST_CASE("K = 8 trained on a mix of presets specialises: memberships are not uniform", "[train][schedule]") {
    Shape s;
    std::vector<float> train;
    for (const char* p : {"leather", "fabric", "brushed_metal", "stone"}) {
        auto X = patches(std::string("synth:") + p + ",size=16,sampling=small,seed=1", &s);
        train.insert(train.end(), X.begin(), X.end());
    }
    engine::MemoryTrainingSet data(s, train);
    engine::TrainParams p;
    p.K = 8;
    p.tau = 24;
    p.batch = 64;
    p.max_iterations = 4;
    p.max_rounds = 14;
    auto be = engine::make_native_train_backend();
    auto st = engine::initial_train_state(s, p);
    REQUIRE(engine::train(data, p, *be, st));
    const auto& last = st.rounds.back();
    std::string h;
    for (size_t k = 0; k < st.hard.size(); ++k) h += (k ? " " : "") + std::to_string(last.confident[k]);
    std::printf("presets K=8: %zu rounds, beta %g -> %g, binary %.3g, entropy %.3f, confident histogram %s, in use %u\n",
                st.rounds.size(), st.rounds[0].beta, st.beta, last.binary, last.entropy, h.c_str(),
                engine::dictionaries_in_use(last, st.points));
    CHECK(last.entropy < 0.5);  // 1 would be uniform memberships
    CHECK(engine::dictionaries_in_use(last, st.points) >= 3);
    const std::string js = engine::train_state_json(p, st);
    CHECK(js.find("\"splits\":[{") != std::string::npos);
    CHECK(js.find("\"beta_start_from_data\":true") != std::string::npos);
}
