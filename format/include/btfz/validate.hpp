// The validator: every check of spec/btfz-v1.md, each finding with a stable id (issues.hpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "btfz/format.hpp"

namespace btfz {

struct Message {
    int id = 0;
    Severity severity = Severity::Error;
    std::string chunk;     // "" for the file as a whole
    int64_t offset = -1;   // absolute byte offset, -1 when no single byte is to blame
    std::string message;
};

struct ValidationResult {
    std::vector<Message> messages;
    bool valid() const;  // no error and no fatal
};

// Throws IoError when the file cannot be read at all. An external ensemble is looked up in the
// file's folder (not finding it is warning 7007).
ValidationResult validate_file(const std::string& path, const ReadLimits& limits = {});
ValidationResult validate_memory(const uint8_t* data, size_t size, const ReadLimits& limits = {},
                                 const std::string& ensemble_dir = "");

const char* severity_name(Severity s);
// `btfz validate` output (spec section "Tool output"); name is the file name as the user gave it.
std::string validation_text(const ValidationResult& r, const std::string& name);
std::string validation_json(const ValidationResult& r);

}  // namespace btfz
