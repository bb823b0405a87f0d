// Where a reader's bytes come from: a memory-mapped or read file, borrowed memory, or a callback.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "btfz/reader.hpp"

namespace btfz {

class Source {
public:
    virtual ~Source() = default;
    virtual uint64_t size() const = 0;
    // Copies [offset, offset + n) into dst; false when the bytes cannot be read. Callers have
    // already checked the range against size().
    virtual bool read(uint64_t offset, void* dst, size_t n) const = 0;
    // A pointer to the bytes without copying, where the source is in memory or mapped; else null.
    virtual const uint8_t* view(uint64_t offset, size_t n) const { return nullptr; }
};

std::unique_ptr<Source> open_file_source(const std::string& path);  // throws IoError
std::unique_ptr<Source> memory_source(const uint8_t* data, size_t size);
std::unique_ptr<Source> callback_source(ReadCallback read, uint64_t size);

}  // namespace btfz
