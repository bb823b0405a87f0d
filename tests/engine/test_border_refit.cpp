// Issue 14's border-aware values (engine/border_refit.hpp) against a direct weighted least squares
// over every kept atom at once, built from the decoder's atoms in the data's own layout.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "btfz/engine/border_refit.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"

using namespace btfz;

namespace {

// Solves A x = b (n x n, column-major) by Gaussian elimination with partial pivoting.
std::vector<double> solve(std::vector<double> A, std::vector<double> b) {
    const size_t n = b.size();
    for (size_t c = 0; c < n; ++c) {
        size_t piv = c;
        for (size_t r = c + 1; r < n; ++r)
            if (std::fabs(A[r + n * c]) > std::fabs(A[piv + n * c])) piv = r;
        for (size_t k = 0; k < n; ++k) std::swap(A[c + n * k], A[piv + n * k]);
        std::swap(b[c], b[piv]);
        for (size_t r = c + 1; r < n; ++r) {
            const double f = A[r + n * c] / A[c + n * c];
            for (size_t k = c; k < n; ++k) A[r + n * k] -= f * A[c + n * k];
            b[r] -= f * b[c];
        }
    }
    std::vector<double> x(n);
    for (size_t i = n; i-- > 0;) {
        double s = b[i];
        for (size_t k = i + 1; k < n; ++k) s -= A[i + n * k] * x[k];
        x[i] = s / A[i + n * i];
    }
    return x;
}

// The weight of data element idx (mode 0 = x fastest, then y) for a patch with `sides`.
double weight_at(uint64_t idx, const Shape& s, unsigned sides, double B) {
    const uint32_t x = uint32_t(idx % s.m1), y = uint32_t((idx / s.m1) % s.m2);
    const bool on = ((sides & engine::kSideLeft) && x == 0) || ((sides & engine::kSideRight) && x + 1 == s.m1) ||
                    ((sides & engine::kSideTop) && y == 0) || ((sides & engine::kSideBottom) && y + 1 == s.m2);
    return on ? 1 + B : 1;
}

// Direct: the kept atoms (the decoder's reconstruction of a unit core) and the normal equations
// of sum_i w_i (X_i - sum_s x_s a_s,i)^2 over every element of the patch.
std::vector<double> direct(engine::Kernels& ref, const Ensemble& e, uint8_t k, const float* X,
                           const std::vector<uint32_t>& loc, unsigned sides, double B) {
    const uint64_t N = e.shape.size(), C = e.core_size(), n = loc.size();
    std::vector<float> unit(n * C, 0.f), atoms(n * N);
    std::vector<uint8_t> dict(n, k);
    for (size_t s = 0; s < n; ++s) unit[s * C + loc[s]] = 1.f;
    ref.reconstruct(unit.data(), dict.data(), uint32_t(n), atoms.data());
    std::vector<double> G(n * n, 0.0), b(n, 0.0);
    for (uint64_t i = 0; i < N; ++i) {
        const double w = weight_at(i, e.shape, sides, B);
        for (size_t s = 0; s < n; ++s) {
            b[s] += w * atoms[s * N + i] * X[i];
            for (size_t t = 0; t < n; ++t) G[s + n * t] += w * atoms[s * N + i] * atoms[t * N + i];
        }
    }
    return solve(G, b);
}

double weighted_error(engine::Kernels& ref, const Ensemble& e, uint8_t k, const float* X,
                      const std::vector<uint32_t>& loc, const std::vector<double>& v, unsigned sides, double B,
                      bool border_only) {
    const uint64_t N = e.shape.size(), C = e.core_size();
    std::vector<float> core(C, 0.f), R(N);
    for (size_t s = 0; s < loc.size(); ++s) core[loc[s]] = float(v[s]);
    ref.reconstruct(core.data(), &k, 1, R.data());
    double err = 0;
    for (uint64_t i = 0; i < N; ++i) {
        const double w = weight_at(i, e.shape, sides, B);
        if (border_only && w == 1) continue;
        err += (border_only ? 1 : w) * (X[i] - R[i]) * (X[i] - R[i]);
    }
    return err;
}

}  // namespace

TEST_CASE("border refit: the sides of a patch that face another patch") {
    // A 3 x 2 grid.
    CHECK(engine::patch_sides(0, 3, 2) == (engine::kSideRight | engine::kSideBottom));
    CHECK(engine::patch_sides(1, 3, 2) == (engine::kSideLeft | engine::kSideRight | engine::kSideBottom));
    CHECK(engine::patch_sides(5, 3, 2) == (engine::kSideLeft | engine::kSideTop));
    CHECK(engine::patch_sides(0, 1, 1) == 0u);
    CHECK_THROWS_AS(engine::BorderRefit(nullptr, 1, nullptr, 1, -1), std::invalid_argument);
}

TEST_CASE("border refit: values equal the direct weighted least squares, both kinds") {
    for (uint32_t joint_rank : {0u, 7u}) {
        CAPTURE(joint_rank);
        const Shape shape{4, 3, 3, 4};
        const Ensemble e = engine::random_orthonormal_ensemble(2, shape, 11 + joint_rank, joint_rank);
        const uint64_t N = shape.size(), C = e.core_size();
        auto ref = engine::make_reference_kernels();
        ref->set_ensemble(e);
        engine::Rng rng(5 + joint_rank);
        std::vector<float> X(N);
        for (auto& x : X) x = float(rng.normal());
        std::vector<float> S(2 * C);
        ref->project(X.data(), 1, S.data());
        // 15 distinct locations, several sharing an angular column.
        std::vector<uint32_t> loc;
        while (loc.size() < 15) {
            const uint32_t l = uint32_t(rng.next() % std::min<uint64_t>(C, 60));
            if (std::find(loc.begin(), loc.end(), l) == loc.end()) loc.push_back(l);
        }
        for (uint8_t k : {uint8_t(0), uint8_t(1)}) {
            const engine::BorderRefit fit(engine::mode_matrix(e, 0, k), shape.m1, engine::mode_matrix(e, 1, k),
                                          shape.m2, 3.0);
            for (unsigned sides : {engine::kSideLeft | engine::kSideBottom, 15u}) {
                std::vector<double> v(loc.size());
                fit.refit(sides, loc.data(), loc.size(), S.data() + k * C, v.data());
                const std::vector<double> want = direct(*ref, e, k, X.data(), loc, sides, 3.0);
                for (size_t i = 0; i < loc.size(); ++i) CHECK(v[i] == Approx(want[i]).margin(1e-5));
                // Against the projections: less border error, more error over the patch.
                std::vector<double> proj(loc.size());
                for (size_t i = 0; i < loc.size(); ++i) proj[i] = S[k * C + loc[i]];
                CHECK(weighted_error(*ref, e, k, X.data(), loc, v, sides, 3.0, true) <
                      weighted_error(*ref, e, k, X.data(), loc, proj, sides, 3.0, true));
                CHECK(weighted_error(*ref, e, k, X.data(), loc, v, sides, 0.0, false) >
                      weighted_error(*ref, e, k, X.data(), loc, proj, sides, 0.0, false));
                // No weight, or no side facing a neighbour: the projections themselves.
                fit.refit(0, loc.data(), loc.size(), S.data() + k * C, v.data());
                for (size_t i = 0; i < loc.size(); ++i) CHECK(v[i] == proj[i]);
            }
            const engine::BorderRefit none(engine::mode_matrix(e, 0, k), shape.m1, engine::mode_matrix(e, 1, k),
                                           shape.m2, 0.0);
            std::vector<double> v(loc.size());
            none.refit(15, loc.data(), loc.size(), S.data() + k * C, v.data());
            for (size_t i = 0; i < loc.size(); ++i) CHECK(v[i] == S[k * C + loc[i]]);
        }
    }
}

TEST_CASE("border refit: a material's values refitted patch by patch, in the canonical order") {
    // 2 x 2 patches of 4 x 3 texels, K = 2 joint dictionaries, two channels on reader slots 0 and 2.
    const Shape shape{4, 3, 3, 4};
    Material m;
    m.width = 8;
    m.height = 6;
    m.m1 = 4;
    m.m2 = 3;
    for (uint32_t i = 0; i < shape.nL; ++i) m.lights.push_back(Direction{0.1f * i, 0});
    for (uint32_t i = 0; i < shape.nV; ++i) m.views.push_back(Direction{0.1f * i, 1});
    m.K = 2;
    const uint32_t P = m.patch_count();
    REQUIRE(P == 4);
    const uint64_t N = shape.size();
    engine::Rng rng(99);
    std::vector<float> data[3];
    for (auto& d : data) {
        d.resize(P * N);
        for (auto& x : d) x = float(rng.normal());
    }
    auto ref = engine::make_reference_kernels();
    for (char name : {'Y', 'V'}) {
        SparseChannel ch;
        ch.name = name;
        ch.ensemble = engine::random_orthonormal_ensemble(2, shape, name, 9);
        const uint64_t C = ch.ensemble.core_size();
        for (uint32_t p = 0; p < P; ++p) {
            ch.membership.push_back(uint8_t(p % 2));
            std::vector<uint32_t> loc;
            while (loc.size() < 10) {
                const uint32_t l = uint32_t(rng.next() % C);
                if (std::find(loc.begin(), loc.end(), l) == loc.end()) loc.push_back(l);
            }
            ch.counts.push_back(uint16_t(loc.size()));
            for (uint32_t l : loc) {
                ch.locations.push_back(l);
                ch.values.push_back(float_to_half(1.f));
            }
        }
        ch.tau = 10;
        m.channels.push_back(ch);
    }
    const std::vector<uint32_t> slots{0, 2};
    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        for (int s = 0; s < 3; ++s)
            if (out[s]) std::copy(data[s].begin() + first * N, data[s].begin() + (first + count) * N, out[s]);
    };
    auto make = [] { return engine::make_reference_kernels(); };
    const Material r = engine::refit_border(make, m, slots, reader, 3, 2.0, 0);
    for (size_t c = 0; c < 2; ++c) {
        const SparseChannel& in = m.channels[c];
        const SparseChannel& out = r.channels[c];
        ref->set_ensemble(in.ensemble);
        REQUIRE(out.counts.size() == P);
        uint64_t a = 0, b = 0;
        for (uint32_t p = 0; p < P; ++p) {
            const std::vector<uint32_t> loc(in.locations.begin() + a, in.locations.begin() + a + in.counts[p]);
            const std::vector<double> want = direct(*ref, in.ensemble, in.membership[p],
                                                    data[slots[c]].data() + p * N, loc,
                                                    engine::patch_sides(p, 2, 2), 2.0);
            CHECK(out.counts[p] == in.counts[p]);  // random data: no value rounds to zero
            for (uint32_t i = 0; i < out.counts[p]; ++i) {
                const uint32_t l = out.locations[b + i];
                const size_t at = size_t(std::find(loc.begin(), loc.end(), l) - loc.begin());
                REQUIRE(at < loc.size());
                CHECK(half_to_float(out.values[b + i]) == Approx(want[at]).epsilon(2e-3).margin(1e-4));
                if (i > 0) CHECK(std::fabs(half_to_float(out.values[b + i])) <= std::fabs(half_to_float(out.values[b + i - 1])));
            }
            a += in.counts[p];
            b += out.counts[p];
        }
    }
    // border 0: the material unchanged; with drop_bits, as quantise_values gives.
    const Material same = engine::refit_border(make, m, slots, reader, 3, 0.0, 0);
    CHECK(same.channels[0].values == m.channels[0].values);
    // Several weights in one pass: each as its own call gives it (0 included).
    const std::vector<double> weights{4.0, 0.0, 2.0};
    const std::vector<Material> many = engine::refit_border(make, m, slots, reader, 3, weights, 0);
    REQUIRE(many.size() == 3);
    for (size_t i = 0; i < 3; ++i) {
        const Material one = engine::refit_border(make, m, slots, reader, 3, weights[i], 0);
        for (size_t c = 0; c < 2; ++c) {
            CHECK(many[i].channels[c].values == one.channels[c].values);
            CHECK(many[i].channels[c].locations == one.channels[c].locations);
            CHECK(many[i].channels[c].counts == one.channels[c].counts);
        }
    }
    CHECK(many[2].channels[0].values == r.channels[0].values);
    CHECK(many[0].channels[0].values != r.channels[0].values);
    CHECK_THROWS_WITH(engine::refit_border(make, m, slots, reader, 3, std::vector<double>{1.0, -1.0}, 0),
                      Catch::Contains("finite and >= 0"));
    const Material q = engine::refit_border(make, m, slots, reader, 2, 2.0, 6);
    const Material want_q = quantise_values(r, 6);
    for (size_t c = 0; c < 2; ++c) {
        CHECK(q.channels[c].values == want_q.channels[c].values);
        CHECK(q.channels[c].locations == want_q.channels[c].locations);
    }
    // Refusals name what is wrong.
    CHECK_THROWS_WITH(engine::refit_border(make, m, {0}, reader, 3, 2.0, 0),
                      Catch::Contains("one reader slot per channel"));
    CHECK_THROWS_WITH(engine::refit_border(make, m, slots, reader, 3, std::nan(""), 0),
                      Catch::Contains("finite and >= 0"));
}
