// Direction tables (UBO2014, Bonn angle files) and their validation.
#include "btfz/io/directions.hpp"

#include <cmath>
#include <stdexcept>

#include "btfz/interp.hpp"
#include "btfz/io/source.hpp"

namespace btfz::io {

std::vector<Direction> ring_directions(const std::vector<Ring>& rings) {
    const double deg = M_PI / 180.0;
    std::vector<Direction> out;
    for (const Ring& r : rings)
        for (int k = 0; k < r.count; ++k) {
            double phi = r.phi_offset_deg + 360.0 * k / r.count;
            while (phi > 180.0) phi -= 360.0;
            while (phi <= -180.0) phi += 360.0;
            out.push_back(Direction{float(r.theta_deg * deg), float(phi * deg)});
        }
    return out;
}

std::vector<Direction> ubo2014_directions() {
    return ring_directions({{0, 1, 0}, {11, 6, 15}, {23.5, 12, 0}, {30, 12, 15}, {37.5, 12, 0},
                            {45, 18, 0}, {52.5, 18, 7.5}, {60, 24, 0}, {67.5, 24, 7.5}, {75, 24, 0}});
}

std::vector<Direction> small_directions() {
    return ring_directions({{0, 1, 0}, {20, 4, 45}, {40, 6, 0}, {58, 7, 25}, {72, 7, 0}});
}

void validate_directions(const std::vector<Direction>& t, const std::string& what) {
    if (t.empty()) throw std::runtime_error(what + ": the direction table is empty");
    std::vector<std::array<float, 3>> v(t.size());
    for (size_t i = 0; i < t.size(); ++i) {
        const std::string id = what + ": direction " + std::to_string(i) + " (theta " + std::to_string(t[i].theta) +
                               ", phi " + std::to_string(t[i].phi) + ")";
        if (!std::isfinite(t[i].theta) || !std::isfinite(t[i].phi)) throw std::runtime_error(id + " is not finite");
        if (t[i].theta < 0) throw std::runtime_error(id + " has a negative polar angle");
        if (t[i].theta > float(M_PI / 2) + 1e-6f) throw std::runtime_error(id + " is below the horizon");
        direction_to_vector(t[i], v[i].data());
        for (size_t j = 0; j < i; ++j) {
            // Chord length ~ angle for close directions, and robust to rounding unlike acos(dot).
            const double dx = double(v[i][0]) - v[j][0], dy = double(v[i][1]) - v[j][1], dz = double(v[i][2]) - v[j][2];
            if (dx * dx + dy * dy + dz * dz < 1e-8) throw std::runtime_error(id + " duplicates direction " + std::to_string(j));
        }
    }
}

}  // namespace btfz::io
