// Atomic file replacement (spec section "Writing"): temporary file in the same folder, flushed,
// then renamed over the target, so readers see the old file or the new one, never a partial one.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace btfz {
void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes);  // throws IoError
}
