// Spec 6.12 (NRMH): which f16 patterns the normalisation table may hold (issue 6005), shared by the
// writer's check and the checking reader.
#pragma once

#include <cstdint>

namespace btfz::detail {

inline bool nrmh_mean_ok(uint16_t h) { return (h & 0x7C00) != 0x7C00; }  // finite
inline bool nrmh_stddev_ok(uint16_t h) { return h > 0 && h < 0x7C00; }   // finite and > 0 (sign bit clear)

}  // namespace btfz::detail
