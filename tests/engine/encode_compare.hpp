// Comparison of an encode result (Algorithm 2) with the reference's, shared by the Vulkan and
// native kernel tests.
#pragma once

#include <catch2/catch.hpp>

#include <cmath>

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

}  // namespace btfz::test
