// The joint angular dictionary kind (spec 6.9) on the Vulkan kernels against the C++ reference, on
// fresh random inputs: projection and reconstruction (the rectangular (nL nV) x r mode product),
// Algorithm 2 (energy and Gram error models, early stop on and off, keep_all), planted sparse data,
// the chunked and dictionary-group paths (a small max_tensors_per_binding), and btfz compress with
// a joint ensemble on a Vulkan device against --device native, and btfz train --joint-rank on a
// Vulkan device (--device 0). Skips where no Vulkan device exists.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include <chrono>
#include <cstdio>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "cli_run.hpp"
#include "encode_compare.hpp"
#include "engine_fixture.hpp"

using namespace btfz;

namespace {

uint64_t fresh_seed() {
    std::random_device rd;
    return (uint64_t(rd()) << 32) ^ rd();
}

bool have_vulkan() { return !engine::list_devices().empty(); }

struct Case {
    Shape s;
    uint32_t r;
};

}  // namespace

TEST_CASE("vulkan joint: projection and reconstruction match the reference (chunked too)", "[vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    // r < nL nV, r = nL nV (square J: 3x5x4x6 r = 24), r = 1, patch modes with A % 4 == 0 (the vec4
    // shader for mode 3) and not, a 1x1 patch.
    const Case cases[] = {{{4, 4, 5, 5}, 7},  {{3, 5, 4, 6}, 24}, {{3, 2, 5, 7}, 9},
                          {{5, 1, 17, 3}, 1}, {{10, 10, 7, 9}, 20}, {{1, 1, 4, 1}, 2}};
    auto& ctx = test::context();
    auto ref = engine::make_reference_kernels();
    std::unique_ptr<engine::Kernels> vk[] = {engine::make_vulkan_kernels(ctx), engine::make_vulkan_kernels(ctx, 1),
                                             engine::make_vulkan_kernels(ctx, 2), engine::make_vulkan_kernels(ctx, 5)};
    uint32_t i = 0;
    for (const Case& c : cases) {
        const Shape& s = c.s;
        const uint32_t K = 1 + (i++ % 3), P = 3;
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i, c.r);
        const uint64_t N = s.size(), C = e.core_size();
        engine::Rng rng(seed ^ (i * 1315423911ull));
        std::vector<float> X(P * N), Sin(P * C);
        for (auto& v : X) v = float(rng.normal());
        for (auto& v : Sin) v = float(rng.normal());
        std::vector<uint8_t> dict(P);
        for (uint32_t p = 0; p < P; ++p) dict[p] = uint8_t(rng.next() % K);
        ref->set_ensemble(e);
        std::vector<float> Sr(P * K * C), Xr(P * N);
        ref->project(X.data(), P, Sr.data());
        ref->reconstruct(Sin.data(), dict.data(), P, Xr.data());
        for (size_t w = 0; w < 4; ++w) {
            INFO("shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " r " << c.r << " K " << K
                          << " binding limit " << (w == 0 ? 0 : w == 1 ? 1 : w == 2 ? 2 : 5));
            vk[w]->set_ensemble(e);
            std::vector<float> Sg(P * K * C, -7.f), Xg(P * N, -7.f);
            vk[w]->project(X.data(), P, Sg.data());
            CHECK(test::max_rel(Sg, Sr) <= 1e-4);
            CHECK(test::rel_error(Sg, Sr) <= 1e-5);
            vk[w]->reconstruct(Sin.data(), dict.data(), P, Xg.data());
            CHECK(test::max_rel(Xg, Xr) <= 1e-4);
            CHECK(test::rel_error(Xg, Xr) <= 1e-5);
        }
        if (c.r == s.nL * s.nV) {
            // Square J: reconstruction of the projection is the identity.
            std::vector<float> Sp(P * C), Xb(P * N);
            for (uint32_t p = 0; p < P; ++p)
                std::copy(Sr.begin() + (p * K + dict[p]) * C, Sr.begin() + (p * K + dict[p] + 1) * C, Sp.begin() + p * C);
            vk[0]->reconstruct(Sp.data(), dict.data(), P, Xb.data());
            CHECK(test::max_rel(Xb, X) <= 1e-4);
        }
    }
    // A dictionary index >= K is refused, as for the separable kind.
    const Ensemble e = engine::random_orthonormal_ensemble(2, Shape{2, 2, 3, 3}, seed, 4);
    vk[0]->set_ensemble(e);
    std::vector<float> S(e.core_size()), X(e.shape.size());
    const uint8_t bad = 2;
    CHECK_THROWS_WITH(vk[0]->reconstruct(S.data(), &bad, 1, X.data()), Catch::Contains("dictionary 2 >= K"));
}

TEST_CASE("vulkan joint: encode matches the reference (energy and Gram, early stop on and off, chunked)", "[vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const std::vector<test::JointCase> cases = {{{4, 4, 5, 5}, 7}, {{3, 5, 4, 6}, 24}, {{3, 2, 5, 7}, 12}, {{4, 4, 9, 6}, 30}};
    auto& ctx = test::context();
    auto ref = engine::make_reference_kernels();
    // Binding limits: none, 1 (one pair per chunk: dictionary groups with membership on the host),
    // 2 (groups of two when K = 3), 3 (one point per chunk when K = 3).
    std::vector<std::unique_ptr<engine::Kernels>> vk;
    std::vector<engine::Kernels*> tested;
    std::vector<std::string> names;
    for (uint32_t l : {0u, 1u, 2u, 3u}) {
        vk.push_back(engine::make_vulkan_kernels(ctx, l));
        tested.push_back(vk.back().get());
        names.push_back("vulkan, binding limit " + std::to_string(l));
    }
    uint32_t fragile = 0, total = 0;
    test::joint_encode_sweep(tested, names, *ref, cases, seed, 6, 10, [](uint32_t i) { return 1 + i % 3; },
                             test::sparse_points, fragile, total);
    CHECK(fragile * 10 <= total);
}

TEST_CASE("vulkan joint: planted sparse joint data give the reference's code (memberships, locations, values)", "[vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const uint64_t seed = fresh_seed();
    INFO("seed " << seed);
    const Shape s{4, 3, 8, 8};
    const uint32_t K = 4, P = 16, r = 24;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed, r);
    const uint64_t C = e.core_size();
    std::vector<uint8_t> planted;
    std::vector<float> core;
    const auto X = test::sparse_points(e, P, 6, 1e-4, seed + 1, &planted, &core);
    auto ref = engine::make_reference_kernels();
    ref->set_ensemble(e);
    for (int model = 0; model < 2; ++model) {
        engine::EncodeParams prm;
        prm.tau = 40;
        prm.epsilon = 1e-6f;
        prm.error_model = model ? ErrorModel::Gram : ErrorModel::Energy;
        std::vector<engine::PointCode> want(P);
        ref->encode(X.data(), P, prm, want.data());
        for (uint32_t limit : {0u, 3u, 5u}) {  // 3 < K: dictionary groups; 5: one point per chunk
            auto vk = engine::make_vulkan_kernels(test::context(), limit);
            vk->set_ensemble(e);
            std::vector<engine::PointCode> g(P);
            vk->encode(X.data(), P, prm, g.data());
            for (uint32_t p = 0; p < P; ++p) {
                INFO("model " << model << " limit " << limit << " point " << p);
                CHECK(g[p].membership == planted[p]);
                CHECK(g[p].membership == want[p].membership);
                CHECK(g[p].reached == want[p].reached);
                CHECK(g[p].dict_count == want[p].dict_count);
                // Planted magnitudes are well apart: the same locations in the same order.
                REQUIRE(g[p].locations == want[p].locations);
                for (size_t z = 0; z < g[p].locations.size(); ++z) {
                    CHECK(core[p * C + g[p].locations[z]] != 0.f);
                    CHECK(g[p].values[z] == Approx(want[p].values[z]).epsilon(1e-4).margin(1e-5));
                }
                // Float projections: the error is the reference's to float rounding of the energy.
                double energy = 0;
                for (uint64_t q = 0; q < s.size(); ++q) energy += double(X[p * s.size() + q]) * X[p * s.size() + q];
                CHECK(g[p].error == Approx(want[p].error).epsilon(1e-3).margin(2e-5 * energy / double(s.size())));
            }
        }
    }
}

TEST_CASE("vulkan joint: the kernels and training take a joint ensemble, and the automatic choice", "[vulkan][joint]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const Ensemble e = engine::random_orthonormal_ensemble(2, Shape{2, 2, 3, 3}, 1, 4);
    auto vk = engine::make_vulkan_kernels(test::context());
    CHECK_NOTHROW(vk->set_ensemble(e));
    auto vt = engine::make_vulkan_train_backend(test::context());
    CHECK_NOTHROW(vt->set_ensemble(e));
    unsetenv("BTFZ_DEVICE");
    // One policy for both kinds and for compress and training.
    engine::Backend automatic("", 0);
    CHECK(automatic.reason().find("joint") == std::string::npos);
    engine::Backend chosen("0", 0);  // --device 0: the Vulkan training backend
    CHECK(!chosen.is_native());
    CHECK_NOTHROW(chosen.make_kernels()->set_ensemble(e));
    auto t = chosen.make_train_backend();
    CHECK(t->name().rfind("vulkan:", 0) == 0);
    CHECK_NOTHROW(t->set_ensemble(e));
}

TEST_CASE("vulkan joint: btfz train --joint-rank R --device 0 trains on the Vulkan device", "[vulkan][joint][cli]") {
    namespace fs = std::filesystem;
    if (!fs::exists(btfz_cli::kBtfz)) { WARN("skipped: " << btfz_cli::kBtfz << " not built"); return; }
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const fs::path d = btfz_cli::scratch("btfz_vk_joint_", "train");
    const std::string common = "train --input synth:leather,size=12 --dicts 2 --tau 12 --max-points 10 "
                               "--max-iterations 2 --max-rounds 2 --joint-rank 6,0,0 --no-log ";
    auto v = btfz_cli::run_in(d, common + "--device 0 --out v.btfz");
    INFO(v.out << v.err);
    REQUIRE(v.rc == 0);
    CHECK((v.out + v.err).find("Vulkan") != std::string::npos);
    CHECK((v.out + v.err).find("Y joint rank 6") != std::string::npos);
    auto n = btfz_cli::run_in(d, common + "--device native --out n.btfz");
    INFO(n.err);
    REQUIRE(n.rc == 0);
    CHECK(btfz_cli::run_in(d, "validate v.btfz").rc == 0);
    const EnsembleSet a = read_ensemble((d / "n.btfz").string()), b = read_ensemble((d / "v.btfz").string());
    REQUIRE(b.channels.size() == a.channels.size());
    REQUIRE(b.channels[0].ensemble.joint());
    CHECK(b.channels[0].ensemble.joint_rank == 6);
    CHECK(!b.channels[1].ensemble.joint());
    // The joint channel trains the same on both backends: dictionaries to float rounding (fp16 in
    // the file). (The separable channels' nL and nV modes see 4 patches: their Z is rank deficient
    // and the polar factor's null-space atoms are arbitrary on either backend; not compared.)
    for (size_t c = 0; c < 1; ++c)
        for (int j = 0; j < 3; ++j) {
            const auto& ma = a.channels[c].ensemble.mode[j];
            const auto& mb = b.channels[c].ensemble.mode[j];
            REQUIRE(ma.size() == mb.size());
            float dmax = 0;
            for (size_t i = 0; i < ma.size(); ++i) dmax = std::max(dmax, std::fabs(ma[i] - mb[i]));
            INFO("channel " << c << " mode " << j + 1 << " max |U_native - U_vk| " << dmax);
            CHECK(dmax < 2e-3);
        }
}

TEST_CASE("vulkan joint: btfz compress with a joint ensemble on a Vulkan device decodes as on native", "[vulkan][joint][cli]") {
    namespace fs = std::filesystem;
    if (!fs::exists(btfz_cli::kBtfz)) { WARN("skipped: " << btfz_cli::kBtfz << " not built"); return; }
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const fs::path d = btfz_cli::scratch("btfz_vk_joint_", "compress");
    // Y joint of rank 12 (the per-material HOSVD, fitted on the host), U and V separable.
    const std::string common = "compress synth:leather,size=40,seed=3 --joint-rank 12,0,0 --tau 60,16,16 ";
    auto n = btfz_cli::run_in(d, common + "--device native --out n.btfz");
    INFO(n.err);
    REQUIRE(n.rc == 0);
    auto v = btfz_cli::run_in(d, common + "--device 0 --out v.btfz");
    INFO(v.out << v.err);
    REQUIRE(v.rc == 0);
    CHECK(v.out.find("Vulkan") != std::string::npos);  // "... s on <device> (<type>, Vulkan)"
    CHECK(n.out.find("Vulkan") == std::string::npos);
    CHECK(btfz_cli::run_in(d, "validate v.btfz").rc == 0);
    const Material a = read_material((d / "n.btfz").string()), b = read_material((d / "v.btfz").string());
    REQUIRE(a.channels.size() == b.channels.size());
    REQUIRE(a.channels[0].ensemble.joint());
    REQUIRE(b.channels[0].ensemble.joint());
    CHECK(b.channels[0].ensemble.joint_rank == 12);
    const Evaluator ea(a), eb(b);
    const Shape s = a.shape();
    for (size_t c = 0; c < a.channels.size(); ++c) {
        // Memberships: equal but where two dictionaries are within float rounding (K = 1 for the
        // HOSVD anyway); counts within one of each other.
        uint32_t same = 0;
        for (size_t p = 0; p < a.channels[c].membership.size(); ++p) same += a.channels[c].membership[p] == b.channels[c].membership[p];
        CHECK(same == a.channels[c].membership.size());
        std::vector<float> va, vb;
        for (uint32_t y = 0; y < a.height; ++y)
            for (uint32_t x = 0; x < a.width; ++x)
                for (uint32_t l = 0; l < s.nL; l += 3)
                    for (uint32_t w = 0; w < s.nV; w += 2) {
                        va.push_back(ea.value(c, x, y, l, w));
                        vb.push_back(eb.value(c, x, y, l, w));
                    }
        INFO("channel " << c);
        // fp16 values and near-tie swaps at the tail of a selection: small, not zero.
        CHECK(test::rel_error(vb, va) <= 2e-3);
        CHECK(test::max_rel(vb, va) <= 2e-2);
    }
    fs::remove_all(d);
}

// Not run by default (hidden tag): the figure of the joint encode on the Vulkan device against the
// native backend in one run, `test_engine "[.vkjoint-bench]"`. 64 patches of 10x10x37x37, a K = 4
// joint ensemble of rank 128, tau 128, epsilon 1e-5, sparse planted data plus noise.
TEST_CASE("vulkan joint: encode timing against native", "[.vkjoint-bench]") {
    if (!have_vulkan()) { WARN("skipped: no Vulkan device"); return; }
    const Shape s{10, 10, 37, 37};
    const uint32_t K = 4, r = 128, P = 64;
    const Ensemble e = engine::random_orthonormal_ensemble(K, s, 11, r);
    const uint64_t N = s.size(), C = e.core_size();
    auto nat = engine::make_native_kernels();
    nat->set_ensemble(e);
    engine::Rng rng(12);
    std::vector<float> S(P * C, 0.f), X(P * N);
    std::vector<uint8_t> dict(P);
    for (uint32_t p = 0; p < P; ++p) {
        dict[p] = uint8_t(rng.next() % K);
        for (uint32_t z = 0; z < 60; ++z) S[p * C + rng.next() % C] = float(rng.normal() * (1.0 + 4.0 * rng.uniform()));
    }
    nat->reconstruct(S.data(), dict.data(), P, X.data());
    for (auto& v : X) v += float(1e-3 * rng.normal());
    auto vk = engine::make_vulkan_kernels(test::context());
    vk->set_ensemble(e);
    engine::EncodeParams prm;
    prm.tau = 128;
    prm.epsilon = 1e-5f;
    auto time = [&](engine::Kernels& k, std::vector<engine::PointCode>& out, int reps) {
        k.encode(X.data(), P, prm, out.data());  // warm: pipelines, buffers, threads
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < reps; ++i) k.encode(X.data(), P, prm, out.data());
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / reps;
    };
    auto time_project = [&](engine::Kernels& k, int reps) {
        std::vector<float> Sp(uint64_t(P) * K * C);
        k.project(X.data(), P, Sp.data());
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < reps; ++i) k.project(X.data(), P, Sp.data());
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / reps;
    };
    std::vector<engine::PointCode> gv(P), gn(P);
    const double tv = time(*vk, gv, 3), tn = time(*nat, gn, 3);
    const double pv = time_project(*vk, 3), pn = time_project(*nat, 3);
    uint32_t same = 0;
    for (uint32_t p = 0; p < P; ++p) same += gv[p].membership == gn[p].membership && gv[p].locations == gn[p].locations;
    std::printf("joint encode, %u patches 10x10x37x37, K %u, r %u, tau %u: %s %.3f s (%.1f patches/s), %s %.3f s "
                "(%.1f patches/s); projection alone %.3f s vs %.3f s; identical codes %u/%u\n",
                P, K, r, prm.tau, vk->name().c_str(), tv, P / tv, nat->name().c_str(), tn, P / tn, pv, pn, same, P);
    CHECK(same >= P - 2);
    // The separable kind at the same shape and K, for scale (its projection: 2 N (m1+m2+nL+nV) flops
    // per pair against the joint kind's 2 (N r + C (m1+m2))).
    const Ensemble sep = engine::random_orthonormal_ensemble(K, s, 11);
    vk->set_ensemble(sep);
    nat->set_ensemble(sep);
    const double sv = time(*vk, gv, 2), sn = time(*nat, gn, 2);
    std::printf("separable encode, same data: %.3f s on Vulkan, %.3f s native\n", sv, sn);
}
