// Quality of trained ensembles on synthetic presets: an ensemble trained on some presets codes
// held-out data at equal tau with higher SNR than K = 1 and than untrained random dictionaries.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/engine/native.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

namespace {

std::vector<float> patches(const std::string& spec, int channel, Shape* shape) {
    auto src = io::open_source(spec);
    const Preprocess pre = io::compute_statistics(*src, io::PreprocessOptions{});
    io::PatchStream ps(*src, pre, 4, 4);  // small patches: a converged training in seconds
    *shape = ps.shape();
    std::vector<float> X(uint64_t(ps.patch_count()) * shape->size());
    float* out[3] = {nullptr, nullptr, nullptr};
    out[channel] = X.data();
    ps.read(0, ps.patch_count(), out[0], out[1], out[2]);
    return X;
}

// SNR in dB of coding X with tau coefficients on the best dictionary of e (no early stop).
double snr_db(engine::Kernels& k, const Ensemble& e, const std::vector<float>& X, uint32_t tau) {
    k.set_ensemble(e);
    const uint64_t N = e.shape.size();
    const uint32_t count = uint32_t(X.size() / N);
    std::vector<engine::PointCode> codes(count);
    engine::EncodeParams ep;
    ep.tau = tau;
    ep.epsilon = 0;
    ep.early_stop = false;
    k.encode(X.data(), count, ep, codes.data());
    double sig = 0, err = 0;
    for (float v : X) sig += double(v) * v;
    for (auto& c : codes) err += c.error * N;
    return 10 * std::log10(sig / err);
}

}  // namespace

TEST_CASE("trained ensemble beats K = 1 and random dictionaries on held-out instances of the presets", "[train][quality]") {
    const std::string opt = ",size=16,sampling=small";
    Shape s;
    std::vector<float> train;
    for (const char* p : {"leather", "fabric", "brushed_metal", "stone"}) {
        auto X = patches(std::string("synth:") + p + opt + ",seed=1", 0, &s);
        train.insert(train.end(), X.begin(), X.end());
    }
    std::vector<float> held;
    for (const char* p : {"leather,seed=7", "fabric,seed=7", "brushed_metal,seed=7", "stone,seed=7"}) {
        auto X = patches(std::string("synth:") + p + opt, 0, &s);
        held.insert(held.end(), X.begin(), X.end());
    }
    const uint32_t tau = 32;
    engine::MemoryTrainingSet data(s, train);
    // Native backend: this test is about quality; the Vulkan backend is checked against the reference
    // in test_vulkan_vs_reference.cpp.
    auto be = engine::make_native_train_backend();
    auto trained = [&](uint32_t K, engine::ErrorScale scale, engine::TrainState* out = nullptr) {
        engine::TrainParams p;
        p.K = K;
        p.tau = tau;
        p.seed = 1;
        p.batch = 64;
        p.max_iterations = 15;
        p.max_rounds = 3;
        p.error_scale = scale;
        auto st = engine::initial_train_state(s, p);
        REQUIRE(engine::train(data, p, *be, st));
        if (out) *out = st;
        return st.ensemble;
    };
    auto vk = engine::make_native_kernels();
    // K = 1 does not depend on the error scale (M = 1 always).
    engine::TrainState st_tot, st_pe;
    const Ensemble e4 = trained(4, engine::ErrorScale::total, &st_tot);
    const Ensemble e4pe = trained(4, engine::ErrorScale::per_element, &st_pe);
    const Ensemble e1 = trained(1, engine::ErrorScale::total);
    const double snr8 = snr_db(*vk, e4, held, tau);
    const double snr8pe = snr_db(*vk, e4pe, held, tau);
    const double snr1 = snr_db(*vk, e1, held, tau);
    auto hist = [](const engine::TrainState& st) {
        std::string h;
        for (size_t k = 0; k < st.hard.size(); ++k) h += (k ? " " : "") + std::to_string(st.hard[k]);
        return h + " (binary " + std::to_string(st.rounds.back().binary) + ")";
    };
    std::printf("training-set SNR: K=4 total %.2f dB, K=4 per-element %.2f dB, K=1 %.2f dB\n",
                snr_db(*vk, e4, train, tau), snr_db(*vk, e4pe, train, tau), snr_db(*vk, e1, train, tau));
    std::printf("training memberships: total %s; per-element %s\n", hist(st_tot).c_str(), hist(st_pe).c_str());
    const double snr_rand = snr_db(*vk, engine::random_orthonormal_ensemble(4, s, 1), held, tau);
    std::printf("quality (Y, %ux%ux%ux%u, tau %u, %zu held-out patches): trained K=4 total %.2f dB, "
                "K=4 per-element %.2f dB, trained K=1 %.2f dB, random K=4 %.2f dB\n",
                s.m1, s.m2, s.nL, s.nV, tau, held.size() / s.size(), snr8, snr8pe, snr1, snr_rand);
    CHECK(snr8 > snr1);
    CHECK(snr8 > snr_rand);
    CHECK(snr8pe > snr1);
    CHECK(snr8pe > snr_rand);
}
