// TrainParams::error_scale: per_element is the total-error annealing at beta / N (memberships,
// Z and the free energy in per-element units), the same in both backends, and recorded.
#include <catch2/catch.hpp>
#include <cmath>

#include "train/train_fixture.hpp"

using namespace btfz;

namespace {
double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b, double* scale) {
    double d = 0, m = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        d = std::max(d, std::fabs(a[i] - b[i]));
        m = std::max(m, std::fabs(a[i]));
    }
    *scale = m;
    return d;
}
}  // namespace

TEST_CASE("per-element error scale equals total at beta / N", "[train][error_scale]") {
    const Shape s{3, 4, 5, 5};
    const uint64_t N = s.size();
    const uint32_t K = 3, tau = 10;
    auto pl = test::planted(K, s, 30, tau, 0.05, 17);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams pt, pe;
    pt.K = pe.K = K;
    pt.tau = pe.tau = tau;
    pt.batch = pe.batch = 8;
    pt.error_scale = engine::ErrorScale::total;
    pe.error_scale = engine::ErrorScale::per_element;
    CHECK(engine::membership_error_factor(pt, s) == 1.0);
    CHECK(engine::membership_error_factor(pe, s) == Approx(1.0 / N));
    auto ref = engine::make_reference_train_backend();
    // A beta (per element) where the memberships are neither uniform nor binary for this data.
    const double beta = 50.0;
    Ensemble et = engine::random_orthonormal_ensemble(K, s, 4), ep = et;
    auto at = engine::train_iteration(data, pt, *ref, beta / N, et);
    auto ap = engine::train_iteration(data, pe, *ref, beta, ep);
    CHECK(at.pairs == ap.pairs);
    CHECK(ap.min_error == Approx(at.min_error).epsilon(1e-12));  // min error stays the squared error
    CHECK(at.free_energy == Approx(ap.free_energy * N).epsilon(1e-9));
    double bin = ap.binary / ap.points;
    INFO("binary " << bin);
    CHECK(bin > 1e-4);  // the memberships are soft here: the check below compares weighted sums
    for (int j = 0; j < 4; ++j) {
        double m = 0;
        const double d = max_abs_diff(at.Z[j], ap.Z[j], &m);
        CHECK(d <= 1e-9 * m);
    }
    for (size_t k = 0; k < K; ++k) CHECK(ap.mass[k] == Approx(at.mass[k]).epsilon(1e-9));

    // Same beta, total scale: memberships are (much) harder than per element.
    Ensemble e2 = engine::random_orthonormal_ensemble(K, s, 4);
    auto a2 = engine::train_iteration(data, pt, *ref, beta, e2);
    CHECK(a2.binary < ap.binary);

    // Recorded in the training metadata.
    auto st = engine::initial_train_state(s, pe);
    CHECK(engine::train_state_json(pe, st).find("\"error_scale\":\"per_element\"") != std::string::npos);
    CHECK(engine::train_state_json(pt, st).find("\"error_scale\":\"total\"") != std::string::npos);
}

TEST_CASE("per-element error scale: Vulkan and reference iterations agree", "[train][error_scale][vulkan]") {
    const Shape s{4, 3, 5, 6};
    const uint32_t K = 3, tau = 10;
    auto pl = test::planted(K, s, 40, tau, 0.05, 21);
    engine::MemoryTrainingSet data(s, pl.X);
    engine::TrainParams p;
    p.K = K;
    p.tau = tau;
    p.batch = 16;
    p.error_scale = engine::ErrorScale::per_element;
    auto ref = engine::make_reference_train_backend();
    auto vk = engine::make_vulkan_train_backend(test::context());
    Ensemble er = engine::random_orthonormal_ensemble(K, s, 3), ev = er;
    for (double beta : {0.02, 50.0}) {
        auto ar = engine::train_iteration(data, p, *ref, beta, er);
        auto av = engine::train_iteration(data, p, *vk, beta, ev);
        REQUIRE(ar.points == av.points);
        CHECK(ar.pairs == av.pairs);
        CHECK(av.free_energy == Approx(ar.free_energy).epsilon(1e-5));
        for (size_t k = 0; k < K; ++k) CHECK(av.mass[k] == Approx(ar.mass[k]).epsilon(1e-4));
        for (int j = 0; j < 4; ++j) {
            double m = 0;
            const double d = max_abs_diff(ar.Z[j], av.Z[j], &m);
            INFO("beta " << beta << " mode " << j << " max |Z_ref - Z_vk| " << d << " of " << m);
            CHECK(d <= 1e-4 * m);
            double du = 0;
            for (size_t i = 0; i < er.mode[j].size(); ++i) du = std::max(du, double(std::fabs(er.mode[j][i] - ev.mode[j][i])));
            CHECK(du < 1e-3);
        }
    }
    CHECK(test::context().validation_errors() == 0);
}
