// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), the per-chunk checksum of spec section
// "Checksums". Chosen over CRC-32 for its better error detection on long payloads (RFC 3720 B.4).
#pragma once

#include <cstddef>
#include <cstdint>

namespace btfz {
// crc32c("123456789") == 0xE3069283. `crc` continues a previous call (start with 0).
uint32_t crc32c(const void* data, size_t size, uint32_t crc = 0);
}
