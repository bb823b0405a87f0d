// engine::TrainDistribution without MPI: N threads, each an engine::train "rank" with its own
// backend, sharing their block accumulators through memory and adding them in block order. For
// N = 1..4 the dictionaries and every statistic are bit-identical to the plain run (the summation
// order belongs to the data, not to the split). Runs wherever the engine builds, MPI or not.
#include <catch2/catch.hpp>

#include <condition_variable>
#include <mutex>
#include <thread>

#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/engine/train.hpp"

using namespace btfz;

namespace {

// A reusable barrier for n threads.
class Barrier {
public:
    explicit Barrier(int n) : n_(n) {}
    void wait() {
        std::unique_lock<std::mutex> l(m_);
        const uint64_t gen = gen_;
        if (++count_ == n_) {
            count_ = 0;
            ++gen_;
            cv_.notify_all();
        } else {
            cv_.wait(l, [&] { return gen_ != gen; });
        }
    }

private:
    std::mutex m_;
    std::condition_variable cv_;
    int n_, count_ = 0;
    uint64_t gen_ = 0;
};

struct Shared {
    explicit Shared(int n) : ranks(n), barrier(n), flags(size_t(n)) {}
    int ranks;
    Barrier barrier;
    std::vector<engine::TrainAccum> blocks;  // the pass's blocks, filled by their owners
    std::vector<int> flags;
    std::mutex m;
};

class ThreadDistribution final : public engine::TrainDistribution {
public:
    ThreadDistribution(Shared& s, int rank) : s_(s), rank_(rank) {}
    std::pair<uint64_t, uint64_t> blocks(uint64_t total) const override {
        return {total * uint64_t(rank_) / uint64_t(s_.ranks), total * uint64_t(rank_ + 1) / uint64_t(s_.ranks)};
    }
    void combine(const std::vector<engine::TrainAccum>& mine, uint64_t total, engine::TrainAccum& sum) override {
        if (rank_ == 0) s_.blocks.assign(total, engine::TrainAccum{});
        s_.barrier.wait();
        const auto [b0, b1] = blocks(total);
        for (uint64_t b = b0; b < b1; ++b) s_.blocks[b] = mine[b - b0];
        s_.barrier.wait();
        for (uint64_t b = 0; b < total; ++b) sum.add(s_.blocks[b]);  // every rank, block order
        s_.barrier.wait();
    }
    bool any(bool flag) override {
        s_.flags[size_t(rank_)] = flag;
        s_.barrier.wait();
        bool r = false;
        for (int f : s_.flags) r |= f != 0;
        s_.barrier.wait();
        return r;
    }

private:
    Shared& s_;
    int rank_;
};

std::vector<float> data(const Shape& s, uint64_t points, uint64_t seed) {
    engine::Rng rng(seed);
    std::vector<float> X(points * s.size());
    for (auto& v : X) v = float(rng.normal());
    return X;
}

}  // namespace

TEST_CASE("a training split over N in-process ranks equals the single run bit for bit", "[mpi][train][distribution]") {
    const Shape s{3, 3, 4, 5};
    const uint64_t points = 53;  // 53 / (4 x 3) = 4.4 blocks: the last block is shorter
    const std::vector<float> X = data(s, points, 7);
    engine::TrainParams p;
    p.K = 3;
    p.tau = 8;
    p.batch = 3;
    p.max_iterations = 3;
    p.max_rounds = 3;
    p.dict_tol = 0;
    REQUIRE(engine::train_block_count(points, p.batch) == 5);
    CHECK(engine::train_block_points(4, 5, points, p.batch) == std::pair<uint64_t, uint64_t>{48, 53});

    engine::MemoryTrainingSet plain_data(s, X);
    auto be = engine::make_native_train_backend(2);
    engine::TrainState ref = engine::initial_train_state(s, p);
    REQUIRE(engine::train(plain_data, p, *be, ref));

    for (int n : {1, 2, 3, 4, 6}) {
        INFO(n << " ranks");
        Shared shared(n);
        std::vector<engine::TrainState> st(static_cast<size_t>(n));
        std::vector<std::thread> threads;
        for (int r = 0; r < n; ++r)
            threads.emplace_back([&, r] {
                engine::MemoryTrainingSet d(s, X);
                auto b = engine::make_native_train_backend(1 + r % 2);  // thread counts differ per rank
                ThreadDistribution dist(shared, r);
                engine::TrainHooks hooks;
                hooks.distribution = &dist;
                st[size_t(r)] = engine::initial_train_state(s, p);
                engine::train(d, p, *b, st[size_t(r)], hooks);
            });
        for (auto& t : threads) t.join();
        for (int r = 0; r < n; ++r) {
            const auto& x = st[size_t(r)];
            CHECK(x.done);
            for (int j = 0; j < 4; ++j) CHECK(x.ensemble.mode[j] == ref.ensemble.mode[j]);
            CHECK(x.beta == ref.beta);
            CHECK(x.mass == ref.mass);
            CHECK(x.hard == ref.hard);
            CHECK(x.points == points);
            REQUIRE(x.rounds.size() == ref.rounds.size());
            for (size_t k = 0; k < x.rounds.size(); ++k) {
                CHECK(x.rounds[k].objective == ref.rounds[k].objective);
                CHECK(x.rounds[k].mean_error == ref.rounds[k].mean_error);
                CHECK(x.rounds[k].dict_change == ref.rounds[k].dict_change);
            }
        }
    }
}

TEST_CASE("a distribution that loses points is an error, not a smaller pass", "[mpi][train][distribution]") {
    // A broken split: every rank claims to own nothing, so the pass sums no point.
    struct Empty final : engine::TrainDistribution {
        std::pair<uint64_t, uint64_t> blocks(uint64_t) const override { return {0, 0}; }
        void combine(const std::vector<engine::TrainAccum>&, uint64_t, engine::TrainAccum&) override {}
        bool any(bool f) override { return f; }
    } empty;
    const Shape s{2, 2, 3, 3};
    engine::MemoryTrainingSet d(s, data(s, 20, 3));
    engine::TrainParams p;
    p.K = 2;
    p.tau = 4;
    p.batch = 2;
    auto be = engine::make_native_train_backend(1);
    engine::TrainState st = engine::initial_train_state(s, p);
    engine::TrainHooks hooks;
    hooks.distribution = &empty;
    CHECK_THROWS_WITH(engine::train(d, p, *be, st, hooks),
                      Catch::Contains("the combined pass holds 0 points, the training set 20"));
}
