// Angular interpolation between sampled directions (SparseBTF supplement Eq. 1), as defined
// normatively in spec/btfz-v1.md section "Angular interpolation". GLSL twin: shaders/btfz_decode.glsl.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "btfz/model.hpp"

namespace btfz {

// The two nearest samples of a direction and their weights (w[0] + w[1] = 1).
struct AngularPair {
    uint32_t index[2] = {0, 0};
    float weight[2] = {1.f, 0.f};
};

inline void direction_to_vector(Direction d, float v[3]) {
    v[0] = std::sin(d.theta) * std::cos(d.phi);
    v[1] = std::sin(d.theta) * std::sin(d.phi);
    v[2] = std::cos(d.theta);
}

// Unit vectors of a direction table (direction_to_vector of each entry), for nearest_two below.
inline std::vector<std::array<float, 3>> direction_vectors(const std::vector<Direction>& table) {
    std::vector<std::array<float, 3>> v(table.size());
    for (size_t i = 0; i < table.size(); ++i) direction_to_vector(table[i], v[i].data());
    return v;
}

// Nearest = largest dot product of unit vectors (smallest great-circle angle); ties go to the lower
// index. The second nearest is the best of the others by the same rule. With angles a0 <= a1
// (a = atan2(|q x t|, q . t), accurate near 0 where acos is not): w0 = a1 / (a0 + a1),
// w1 = a0 / (a0 + a1); when a0 + a1 == 0, or the table has one direction, w = (1, 0) and both
// indices name the nearest. `table` holds the table's unit vectors (direction_vectors).
inline AngularPair nearest_two(const std::vector<std::array<float, 3>>& table, Direction d) {
    float q[3];
    direction_to_vector(d, q);
    AngularPair r;
    float best[2] = {-2.f, -2.f};
    float vec[2][3] = {{0, 0, 1}, {0, 0, 1}};
    for (uint32_t i = 0; i < table.size(); ++i) {
        const float* t = table[i].data();
        const float dot = q[0] * t[0] + q[1] * t[1] + q[2] * t[2];
        if (dot > best[0]) {
            for (int c = 0; c < 3; ++c) { vec[1][c] = vec[0][c]; vec[0][c] = t[c]; }
            best[1] = best[0]; r.index[1] = r.index[0];
            best[0] = dot; r.index[0] = i;
        } else if (dot > best[1]) {
            for (int c = 0; c < 3; ++c) vec[1][c] = t[c];
            best[1] = dot; r.index[1] = i;
        }
    }
    if (table.size() < 2) {
        r.index[1] = r.index[0];
        return r;
    }
    auto angle = [&q](const float* t, float dot) {
        const float cx = q[1] * t[2] - q[2] * t[1], cy = q[2] * t[0] - q[0] * t[2], cz = q[0] * t[1] - q[1] * t[0];
        return std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), dot);
    };
    const float a0 = angle(vec[0], best[0]);
    const float a1 = angle(vec[1], best[1]);
    if (a0 + a1 <= 0.f) {
        r.weight[0] = 1.f; r.weight[1] = 0.f;
        return r;
    }
    r.weight[0] = a1 / (a0 + a1);
    r.weight[1] = a0 / (a0 + a1);
    return r;
}

inline AngularPair nearest_two(const std::vector<Direction>& table, Direction d) { return nearest_two(direction_vectors(table), d); }

}  // namespace btfz
