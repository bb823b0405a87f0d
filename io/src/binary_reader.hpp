// Bounds-checked little-endian reading of whole files for the importers; every error names the
// file and the byte offset so a truncated or inconsistent input is reported, never read past.
#pragma once

#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace btfz::io::detail {

inline std::vector<uint8_t> read_whole_file(const std::string& path) {
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    if (!f) throw std::runtime_error(path + ": cannot open file");
    const std::streamoff n = f.tellg();
    if (n < 0) throw std::runtime_error(path + ": cannot determine file size");
    std::vector<uint8_t> data(static_cast<size_t>(n));
    f.seekg(0);
    if (n > 0 && !f.read(reinterpret_cast<char*>(data.data()), n))
        throw std::runtime_error(path + ": read error");
    return data;
}

// Host byte order is assumed little-endian (x86-64 and AArch64 Linux); the format is LE.
class ByteCursor {
public:
    ByteCursor(const uint8_t* data, uint64_t size, std::string name)
        : data_(data), size_(size), name_(std::move(name)) {}

    uint64_t offset() const { return pos_; }
    uint64_t remaining() const { return size_ - pos_; }
    const std::string& name() const { return name_; }

    [[noreturn]] void fail(const std::string& what) const {
        throw std::runtime_error(name_ + ": " + what + " (at byte " + std::to_string(pos_) + ")");
    }
    void need(uint64_t n, const char* what) const {
        if (n > remaining())
            fail(std::string("truncated: ") + what + " needs " + std::to_string(n) + " bytes, " +
                 std::to_string(remaining()) + " left");
    }
    template <class T>
    T get(const char* what) {
        need(sizeof(T), what);
        T v;
        std::memcpy(&v, data_ + pos_, sizeof(T));
        pos_ += sizeof(T);
        return v;
    }
    const uint8_t* take(uint64_t n, const char* what) {
        need(n, what);
        const uint8_t* p = data_ + pos_;
        pos_ += n;
        return p;
    }
    void seek(uint64_t p) { pos_ = p; }

private:
    const uint8_t* data_;
    uint64_t size_;
    std::string name_;
    uint64_t pos_ = 0;
};

}  // namespace btfz::io::detail
