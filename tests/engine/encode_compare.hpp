// Comparison of an encode result (Algorithm 2) with the reference's, shared by the Vulkan and
// native kernel tests.
#pragma once

#include <catch2/catch.hpp>

#include <cmath>
#include <vector>
#include <string>
#include <algorithm>

#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/kernels.hpp"

namespace btfz::test {

// The device projects in float, so its errors differ from the double reference by float rounding of
// the coefficient energies: about 1e-6 of ||X||^2 / N per element, whatever the error itself is.
// `scale` is that energy per element of the point; decisions within a few of these of epsilon are
// fragile (either side is right) and are counted instead of compared.
inline bool near_threshold(const engine::PointCode& r, double eps, double margin) {
    for (double e : r.dict_error)
        if (std::fabs(e - eps) <= margin) return true;
    return false;
}

inline void compare(const engine::PointCode& g, const engine::PointCode& r, double eps, double scale, uint32_t& fragile) {
    const double margin = 2e-5 * scale;
    if (near_threshold(r, eps, margin)) {
        ++fragile;
        return;
    }
    REQUIRE(g.membership == r.membership);
    REQUIRE(g.dict_count == r.dict_count);
    for (size_t k = 0; k < r.dict_error.size(); ++k)
        CHECK(g.dict_error[k] == Approx(r.dict_error[k]).epsilon(1e-4).margin(margin));
    REQUIRE(g.locations.size() == r.locations.size());
    uint32_t mismatched = 0;
    for (size_t z = 0; z < r.locations.size(); ++z) {
        if (g.locations[z] != r.locations[z]) {
            // Only allowed where |s| values are equal to float rounding (near-ties).
            ++mismatched;
            CHECK(std::fabs(std::fabs(g.values[z]) - std::fabs(r.values[z])) <= 1e-5 * std::fabs(r.values[0]));
            continue;
        }
        CHECK(g.values[z] == Approx(r.values[z]).epsilon(1e-4).margin(1e-5 * std::fabs(r.values[0])));
    }
    CHECK(mismatched <= r.locations.size() / 10);
}

// Algorithm 2 of each kernel in `tested` against `ref` on joint ensembles, one per case (shape,
// rank) with K = k_of(case number from 1): P points of nnz planted coefficients plus noise, both
// error models, early stop on and off (keep_all when off), tau from the core size. `names` label
// the tested kernels in failure messages. Adds to fragile / total as compare() does.
struct JointCase {
    Shape s;
    uint32_t r;
};
template <class Points>
inline void joint_encode_sweep(const std::vector<engine::Kernels*>& tested, const std::vector<std::string>& names,
                               engine::Kernels& ref, const std::vector<JointCase>& cases, uint64_t seed, uint32_t P,
                               uint32_t nnz, uint32_t (*k_of)(uint32_t), const Points& points, uint32_t& fragile,
                               uint32_t& total) {
    uint32_t i = 0;
    for (const JointCase& c : cases) {
        ++i;
        const Shape& s = c.s;
        const uint32_t K = k_of(i);
        const Ensemble e = engine::random_orthonormal_ensemble(K, s, seed + i, c.r);
        ref.set_ensemble(e);
        for (auto* k : tested) k->set_ensemble(e);
        const std::vector<float> X = points(e, P, nnz, 0.02, seed ^ (i * 77), nullptr, nullptr);
        for (int model = 0; model < 2; ++model)
            for (int stop = 0; stop < 2; ++stop) {
                engine::EncodeParams prm;
                prm.tau = uint32_t(std::min<uint64_t>(e.core_size(), 5 + e.core_size() / 9 + i * 3));
                prm.epsilon = 5e-4f;
                prm.early_stop = stop != 0;
                prm.error_model = model ? ErrorModel::Gram : ErrorModel::Energy;
                prm.keep_all = stop == 0;
                std::vector<engine::PointCode> r(P);
                ref.encode(X.data(), P, prm, r.data());
                for (size_t w = 0; w < tested.size(); ++w) {
                    std::vector<engine::PointCode> g(P);
                    tested[w]->encode(X.data(), P, prm, g.data());
                    INFO(names[w] << ": shape " << s.m1 << "x" << s.m2 << "x" << s.nL << "x" << s.nV << " r " << c.r
                                  << " K " << K << " tau " << prm.tau << " model " << model << " stop " << stop);
                    for (uint32_t p = 0; p < P; ++p) {
                        INFO("point " << p);
                        double energy = 0;
                        for (uint64_t q = 0; q < s.size(); ++q) energy += double(X[p * s.size() + q]) * X[p * s.size() + q];
                        compare(g[p], r[p], prm.epsilon, energy / double(s.size()), fragile);
                        for (uint32_t l : g[p].locations) CHECK(l < e.core_size());
                        if (prm.keep_all) {
                            REQUIRE(g[p].all_locations.size() == K);
                            for (uint32_t k = 0; k < K; ++k) CHECK(g[p].all_locations[k].size() == g[p].dict_count[k]);
                            CHECK(g[p].all_locations[g[p].membership] == g[p].locations);
                        } else {
                            CHECK(g[p].all_locations.empty());
                        }
                        ++total;
                    }
                }
            }
    }
}

}  // namespace btfz::test
