// Shared helpers of the io tests: the shared-data guard and scratch folders.
#pragma once

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace btfz_test {

inline std::string shared_data(const std::string& rel) {
    return std::string(BTFZ_SHARED_DIR) + "/data/sparsebtf/" + rel;
}
inline bool have_shared() { return std::filesystem::exists(shared_data("dictionaries/DictEnsOrth4DU.bin")); }

// A fresh, empty scratch folder under the build tree.
inline std::filesystem::path scratch(const std::string& name) {
    const auto p = std::filesystem::path(BTFZ_BINARY_DIR) / "test_io_scratch" / name;
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p;
}

inline void write_bytes(const std::filesystem::path& p, const std::vector<uint8_t>& b) {
    std::ofstream f(p, std::ios::binary);
    f.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}

// Little-endian byte writer for hand-built test files.
struct Bytes {
    std::vector<uint8_t> b;
    template <class T>
    Bytes& put(T v) {
        const auto* p = reinterpret_cast<const uint8_t*>(&v);
        b.insert(b.end(), p, p + sizeof(T));
        return *this;
    }
    Bytes& raw(const void* d, size_t n) {
        const auto* p = static_cast<const uint8_t*>(d);
        b.insert(b.end(), p, p + n);
        return *this;
    }
};

}  // namespace btfz_test
