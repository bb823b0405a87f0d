// The C API: distinct return codes per failure kind (on the conformance files), and the same
// values as the C++ evaluator.
#include <catch2/catch.hpp>

#include <cstring>

#include "btfz/btfz.h"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/half.hpp"
#include "support.hpp"

namespace {
std::string conformance(const std::string& name) { return std::string(BTFZ_SOURCE_DIR) + "/spec/conformance/files/" + name + ".btfz"; }
int open_code(const std::string& name) {
    btfz_file* f = nullptr;
    const int r = btfz_open_file(conformance(name).c_str(), nullptr, &f);
    if (r == BTFZ_OK) REQUIRE(f != nullptr);
    else REQUIRE(f == nullptr);
    btfz_close(f);
    return r;
}
}  // namespace

TEST_CASE("C API return codes name the kind of failure") {
    CHECK(open_code("valid_tiny") == BTFZ_OK);
    CHECK(open_code("valid_external") == BTFZ_OK);
    CHECK(open_code("error_2001_identifier") == BTFZ_ERROR_HEADER);
    CHECK(open_code("error_2005_header_checksum") == BTFZ_ERROR_HEADER);
    CHECK(open_code("error_2003_major_version") == BTFZ_ERROR_VERSION);
    CHECK(open_code("error_1001_shorter_than_header") == BTFZ_ERROR_TRUNCATED);
    CHECK(open_code("error_2006_truncated") == BTFZ_ERROR_TRUNCATED);
    CHECK(open_code("error_3009_unknown_critical") == BTFZ_ERROR_UNSUPPORTED);
    CHECK(open_code("error_3013_chunk_count_limit") == BTFZ_ERROR_LIMITS);
    CHECK(open_code("warning_7007_ensemble_missing") == BTFZ_ERROR_ENSEMBLE);
    CHECK(open_code("error_8003_membership") == BTFZ_ERROR_CORRUPT);
    CHECK(std::string(btfz_error_message()).find("MEMB[Y] tile 0 at byte") != std::string::npos);
    CHECK(open_code("does_not_exist") == BTFZ_ERROR_IO);
    CHECK(std::string(btfz_result_name(BTFZ_ERROR_LIMITS)) == "BTFZ_ERROR_LIMITS");
    btfz_file* f = nullptr;
    CHECK(btfz_open_file(nullptr, nullptr, &f) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_open_memory("x", 1, nullptr, nullptr) == BTFZ_ERROR_ARGUMENT);
    btfz_limits tight{16, 1u << 20, 100};
    CHECK(btfz_open_file(conformance("valid_tiny").c_str(), &tight, &f) == BTFZ_ERROR_LIMITS);
}

TEST_CASE("C API streams, dictionaries and evaluation match the C++ model") {
    const btfz::Material m = btfz::test::random_material({}, 31);
    const std::vector<uint8_t> bytes = btfz::write_material_memory(m);
    btfz_file* f = nullptr;
    auto read = [](void* user, uint64_t off, void* dst, uint64_t n) -> uint64_t {
        std::memcpy(dst, static_cast<const std::vector<uint8_t>*>(user)->data() + off, size_t(n));
        return n;
    };
    REQUIRE(btfz_open_callback(read, const_cast<std::vector<uint8_t>*>(&bytes), bytes.size(), nullptr, &f) == BTFZ_OK);
    btfz_info info;
    REQUIRE(btfz_get_info(f, &info) == BTFZ_OK);
    CHECK(info.width == 23);
    CHECK(info.patches_x == 6);
    CHECK(info.channel_count == 3);
    CHECK(info.preprocess_flags == 7);
    float th, ph;
    REQUIRE(btfz_get_direction(f, 1, 3, &th, &ph) == BTFZ_OK);
    CHECK(th == m.views[3].theta);
    CHECK(btfz_get_direction(f, 1, 4, &th, &ph) == BTFZ_ERROR_ARGUMENT);

    const btfz::SparseChannel& u = m.channels[1];
    const void* data;
    uint64_t n;
    REQUIRE(btfz_get_stream(f, 1, BTFZ_STREAM_LOCATIONS, &data, &n) == BTFZ_OK);
    REQUIRE(n == 3 * u.locations.size());
    const uint8_t* p = static_cast<const uint8_t*>(data);
    for (size_t i = 0; i < u.locations.size(); ++i) REQUIRE((p[3 * i] | p[3 * i + 1] << 8 | p[3 * i + 2] << 16) == int(u.locations[i]));
    REQUIRE(btfz_get_stream(f, 1, BTFZ_STREAM_FIRST, &data, &n) == BTFZ_OK);
    REQUIRE(n == 4 * (u.counts.size() + 1));
    uint32_t last;
    std::memcpy(&last, static_cast<const uint8_t*>(data) + n - 4, 4);
    CHECK(last == u.locations.size());
    const uint16_t* d;
    REQUIRE(btfz_get_dictionary(f, 1, &d, &n) == BTFZ_OK);
    REQUIRE(n == u.ensemble.element_count());
    CHECK(btfz::half_to_float(d[5]) == u.ensemble.mode[0][5]);

    const btfz::Evaluator ev(m);
    float a[3], b[3], value;
    REQUIRE(btfz_eval_sampled(f, 22, 16, 4, 3, a) == BTFZ_OK);
    ev.rgb(22, 16, 4, 3, b);
    for (int k = 0; k < 3; ++k) CHECK(a[k] == b[k]);
    REQUIRE(btfz_eval_direction(f, 1, 2, 0.4f, 1.f, 0.2f, -1.f, a) == BTFZ_OK);
    ev.rgb_at(1, 2, {0.4f, 1.f}, {0.2f, -1.f}, b);
    for (int k = 0; k < 3; ++k) CHECK(a[k] == b[k]);
    REQUIRE(btfz_eval_channel(f, 2, 3, 3, 1, 1, &value) == BTFZ_OK);
    CHECK(value == ev.value(2, 3, 3, 1, 1));
    CHECK(btfz_eval_sampled(f, 23, 0, 0, 0, a) == BTFZ_ERROR_ARGUMENT);
    btfz_close(f);
}

TEST_CASE("C API GPU words equal pack_gpu_material of the C++ model") {
    for (const char* name : {"valid_tiled_zstd", "valid_sparse_edge_tiles", "valid_rgb_unnormalised"}) {
        btfz_file* f = nullptr;
        REQUIRE(btfz_open_file(conformance(name).c_str(), nullptr, &f) == BTFZ_OK);
        const uint32_t* words = nullptr;
        uint64_t count = 0;
        REQUIRE(btfz_get_gpu_words(f, &words, &count) == BTFZ_OK);
        const auto want = btfz::pack_gpu_material(btfz::read_material(conformance(name)));
        REQUIRE(count == want.size());
        CHECK(std::vector<uint32_t>(words, words + count) == want);
        CHECK(words[btfz::kGpuMagic] == btfz::kGpuMagicValue);
        btfz_close(f);
    }
    CHECK(btfz_get_gpu_words(nullptr, nullptr, nullptr) == BTFZ_ERROR_ARGUMENT);
}
