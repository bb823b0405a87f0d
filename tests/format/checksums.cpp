// Checksum and hash functions against their published test vectors.
#include <catch2/catch.hpp>

#include <cstring>

#include "../format/src/crc32c.hpp"
#include "../format/src/sha256.hpp"
#include "btfz/format.hpp"

TEST_CASE("crc32c matches the RFC 3720 check value and test vectors") {
    CHECK(btfz::crc32c("123456789", 9) == 0xE3069283u);
    uint8_t zeros[32] = {}, ones[32];
    std::memset(ones, 0xFF, sizeof ones);
    CHECK(btfz::crc32c(zeros, 32) == 0x8A9136AAu);  // RFC 3720 B.4
    CHECK(btfz::crc32c(ones, 32) == 0x62A8AB43u);
    // Continuation gives the same result as one call.
    CHECK(btfz::crc32c("6789", 4, btfz::crc32c("12345", 5)) == 0xE3069283u);
}

TEST_CASE("sha256 matches FIPS 180-4 examples") {
    auto hex = [](const std::string& s) {
        btfz::Sha256 h;
        h.update(s.data(), s.size());
        return btfz::hash_hex(h.finish());
    };
    CHECK(hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
          "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    btfz::Sha256 h;
    const std::string a(1000, 'a');
    for (int i = 0; i < 1000; ++i) h.update(a.data(), a.size());
    CHECK(btfz::hash_hex(h.finish()) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}
