// Direction tables: the UBO2014 dome (declared in source.hpp), a small ring set for fast runs, and the
// checks every table read from a file must pass.
#pragma once

#include <string>
#include <vector>

#include "btfz/model.hpp"

namespace btfz::io {

// Rings of polar angle theta_i (degrees) with count_i directions each, phi = offset_i + 360 k / count_i,
// phi wrapped to (-180, 180].
struct Ring {
    double theta_deg;
    int count;
    double phi_offset_deg;
};
std::vector<Direction> ring_directions(const std::vector<Ring>& rings);

// 25 directions on 5 rings (0, 20, 40, 58, 72 degrees: 1 + 4 + 6 + 7 + 7) for fast runs and tests.
std::vector<Direction> small_directions();

// Throws std::runtime_error "<what>: direction i ..." when a direction is not finite, lies below the
// horizon (theta > pi/2) or duplicates an earlier one (angle between them < 1e-4 rad).
void validate_directions(const std::vector<Direction>& table, const std::string& what);

}  // namespace btfz::io
