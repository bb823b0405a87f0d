// SHA-256 (FIPS 180-4), the content hash that names an ensemble file (spec "Ensemble identity").
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace btfz {

class Sha256 {
public:
    Sha256();
    void update(const void* data, size_t size);
    std::array<uint8_t, 32> finish();

private:
    void block(const uint8_t* p);
    uint32_t h_[8];
    uint8_t buf_[64];
    size_t used_ = 0;
    uint64_t total_ = 0;
};

}  // namespace btfz
