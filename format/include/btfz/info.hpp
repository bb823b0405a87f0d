// `btfz info`: what a file holds and how its bytes split between the storage formula and the rest.
#pragma once

#include <string>

#include "btfz/format.hpp"

namespace btfz {

// Reads header, index and metadata only (no tile is decompressed). Throws FormatError or IoError.
std::string info_text(const std::string& path, const ReadLimits& limits = {});
std::string info_json(const std::string& path, const ReadLimits& limits = {});
std::string info_text_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {});
std::string info_json_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {});

}  // namespace btfz
