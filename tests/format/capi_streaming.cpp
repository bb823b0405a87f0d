// The C API's streaming handles (tiles on demand, residency, prefixes of coefficients), its batch
// evaluation and its run-time version.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>

#include "btfz/btfz.h"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/half.hpp"
#include "support.hpp"

namespace {
struct Bytes {
    std::vector<uint8_t> data;
    uint64_t read = 0;  // bytes handed to the library so far
};
uint64_t read_bytes(void* user, uint64_t off, void* dst, uint64_t n) {
    auto* b = static_cast<Bytes*>(user);
    std::memcpy(dst, b->data.data() + off, size_t(n));
    b->read += n;
    return n;
}

// 4 x 3 tiles of 2 x 2 patches; width and height multiples of the patch size.
btfz::Material tiled_material(bool full) {
    btfz::test::Params p;
    p.width = 32;
    p.height = 18;
    p.m1 = 4;
    p.m2 = 3;
    p.tau = 12;
    p.full = full;
    return btfz::test::random_material(p, 7);
}
btfz::WriteOptions small_tiles() {
    btfz::WriteOptions o;
    o.tile_patches_x = 2;
    o.tile_patches_y = 2;
    return o;
}
}  // namespace

TEST_CASE("C API reports its version at run time") {
    CHECK(std::string(btfz_version()) == BTFZ_VERSION);
    CHECK(std::string(btfz_version()) == BTFZ_VERSION_STRING);  // the build's project version
    CHECK(btfz_c_api_version() == BTFZ_C_API_VERSION);
    CHECK(std::string(BTFZ_VERSION) ==
          std::to_string(BTFZ_VERSION_MAJOR) + "." + std::to_string(BTFZ_VERSION_MINOR) + "." + std::to_string(BTFZ_VERSION_PATCH));
}

TEST_CASE("C API streaming: open reads no tile, tiles load and drop on demand, absent texels are an error") {
    const btfz::Material m = tiled_material(false);
    Bytes src{btfz::write_material_memory(m, small_tiles())};
    btfz_file* s = nullptr;
    REQUIRE(btfz_open_callback_streaming(read_bytes, &src, src.data.size(), nullptr, &s) == BTFZ_OK);
    const uint64_t at_open = src.read;
    CHECK(at_open < src.data.size() / 2);  // header, index, metadata and dictionaries only
    btfz_file* whole = nullptr;
    REQUIRE(btfz_open_memory(src.data.data(), src.data.size(), nullptr, &whole) == BTFZ_OK);

    uint32_t tiles = 0;
    REQUIRE(btfz_tile_count(s, &tiles) == BTFZ_OK);
    CHECK(tiles == 12);  // ceil(8 / 2) x ceil(6 / 2)
    uint32_t t = 0;
    REQUIRE(btfz_tile_of_texel(s, 31, 17, &t) == BTFZ_OK);
    CHECK(t == 11);
    REQUIRE(btfz_tile_of_texel(s, 9, 7, &t) == BTFZ_OK);  // patch (2, 2): tile (1, 1)
    CHECK(t == 5);
    int resident = -1;
    uint32_t prefix = 0;
    REQUIRE(btfz_get_residency(s, 5, &resident, &prefix) == BTFZ_OK);
    CHECK(resident == 0);

    float a[3], b[3];
    CHECK(btfz_eval_sampled(s, 9, 7, 1, 2, a) == BTFZ_ERROR_NOT_RESIDENT);
    CHECK(std::string(btfz_error_message()).find("tile 5") != std::string::npos);
    float v = 0;
    CHECK(btfz_eval_channel(s, 0, 9, 7, 1, 2, &v) == BTFZ_ERROR_NOT_RESIDENT);
    CHECK(btfz_eval_direction(s, 9, 7, 0.3f, 0.1f, 0.2f, 2.f, a) == BTFZ_ERROR_NOT_RESIDENT);
    const void* data = nullptr;
    uint64_t n = 0;
    CHECK(btfz_get_stream(s, 0, BTFZ_STREAM_VALUES, &data, &n) == BTFZ_ERROR_NOT_RESIDENT);

    REQUIRE(btfz_load_tile(s, 5, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    CHECK(src.read > at_open);
    CHECK(src.read - at_open < (src.data.size() - at_open) / 4);  // one tile of twelve
    REQUIRE(btfz_get_residency(s, 5, &resident, &prefix) == BTFZ_OK);
    CHECK(resident == 1);
    CHECK(prefix == BTFZ_ALL_COEFFICIENTS);
    // Every texel of tile 5 equals the whole-material handle; its neighbours stay absent.
    for (uint32_t y = 6; y < 12; ++y)
        for (uint32_t x = 8; x < 16; ++x) {
            REQUIRE(btfz_eval_sampled(s, x, y, 3, 1, a) == BTFZ_OK);
            REQUIRE(btfz_eval_sampled(whole, x, y, 3, 1, b) == BTFZ_OK);
            for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
            REQUIRE(btfz_eval_direction(s, x, y, 0.5f, 1.f, 0.7f, -2.f, a) == BTFZ_OK);
            REQUIRE(btfz_eval_direction(whole, x, y, 0.5f, 1.f, 0.7f, -2.f, b) == BTFZ_OK);
            for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
        }
    CHECK(btfz_eval_sampled(s, 7, 6, 0, 0, a) == BTFZ_ERROR_NOT_RESIDENT);
    CHECK(btfz_eval_sampled(s, 16, 6, 0, 0, a) == BTFZ_ERROR_NOT_RESIDENT);

    REQUIRE(btfz_drop_tile(s, 5) == BTFZ_OK);
    CHECK(btfz_eval_sampled(s, 9, 7, 1, 2, a) == BTFZ_ERROR_NOT_RESIDENT);
    uint64_t held = 1;
    REQUIRE(btfz_resident_bytes(s, &held) == BTFZ_OK);
    CHECK(held == 0);

    // With every tile loaded in full the streams and GPU words are the whole material's.
    for (uint32_t i = 0; i < tiles; ++i) REQUIRE(btfz_load_tile(s, i, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    for (uint32_t c = 0; c < 3; ++c)
        for (int st = BTFZ_STREAM_MEMBERSHIP; st <= BTFZ_STREAM_FIRST; ++st) {
            const void *ds, *dw;
            uint64_t ns, nw;
            REQUIRE(btfz_get_stream(s, c, st, &ds, &ns) == BTFZ_OK);
            REQUIRE(btfz_get_stream(whole, c, st, &dw, &nw) == BTFZ_OK);
            REQUIRE(ns == nw);
            CHECK(std::memcmp(ds, dw, size_t(ns)) == 0);
        }
    const uint32_t *ws, *ww;
    uint64_t cs, cw;
    REQUIRE(btfz_get_gpu_words(s, &ws, &cs) == BTFZ_OK);
    REQUIRE(btfz_get_gpu_words(whole, &ww, &cw) == BTFZ_OK);
    REQUIRE(cs == cw);
    CHECK(std::memcmp(ws, ww, size_t(cs) * 4) == 0);
    uint64_t whole_bytes = 0;
    REQUIRE(btfz_resident_bytes(s, &held) == BTFZ_OK);
    REQUIRE(btfz_resident_bytes(whole, &whole_bytes) == BTFZ_OK);
    uint64_t coefficients = 0;
    for (const auto& ch : m.channels) coefficients += ch.locations.size();
    CHECK(held == 3 * 3 * uint64_t(m.patch_count()) + 5 * coefficients);  // spec 6.7 terms
    CHECK(held == whole_bytes);

    // Bad arguments.
    CHECK(btfz_load_tile(s, tiles, BTFZ_ALL_COEFFICIENTS) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_drop_tile(s, tiles) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_load_tile(whole, 0, BTFZ_ALL_COEFFICIENTS) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_get_residency(whole, 3, &resident, &prefix) == BTFZ_OK);
    CHECK(resident == 1);
    CHECK(btfz_tile_of_texel(s, 32, 0, &t) == BTFZ_ERROR_ARGUMENT);
    btfz_close(s);
    btfz_close(whole);
}

TEST_CASE("C API streaming: a corrupt tile fails its load, not the open, and leaves it absent") {
    const btfz::Material m = tiled_material(false);
    std::vector<uint8_t> bytes = btfz::write_material_memory(m, small_tiles());
    btfz_file* s = nullptr;
    REQUIRE(btfz_open_memory_streaming(bytes.data(), bytes.size(), nullptr, &s) == BTFZ_OK);
    // Flip one byte near the end of the file: the last tile's chunks are written last.
    bytes[bytes.size() - 40] ^= 0x5a;
    int failures = 0;
    for (uint32_t t = 0; t < 12; ++t) {
        const int r = btfz_load_tile(s, t, BTFZ_ALL_COEFFICIENTS);
        if (r != BTFZ_OK) {
            ++failures;
            CHECK((r == BTFZ_ERROR_CORRUPT || r == BTFZ_ERROR_TRUNCATED));
            CHECK(std::string(btfz_error_message()).find("tile") != std::string::npos);
            int resident = 1;
            REQUIRE(btfz_get_residency(s, t, &resident, nullptr) == BTFZ_OK);
            CHECK(resident == 0);
        }
    }
    CHECK(failures >= 1);
    btfz_close(s);

    // A source that fails after the open (a stream that broke): the load fails with an I/O code.
    struct Cut {
        const std::vector<uint8_t>* data;
        uint64_t limit;
    };
    auto read_cut = [](void* user, uint64_t off, void* dst, uint64_t n) -> uint64_t {
        auto* c = static_cast<Cut*>(user);
        if (off + n > c->limit) return 0;
        std::memcpy(dst, c->data->data() + off, size_t(n));
        return n;
    };
    const std::vector<uint8_t> good = btfz::write_material_memory(m, small_tiles());
    Cut cut{&good, good.size()};
    REQUIRE(btfz_open_callback_streaming(read_cut, &cut, good.size(), nullptr, &s) == BTFZ_OK);
    REQUIRE(btfz_load_tile(s, 0, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    cut.limit = 0;
    CHECK(btfz_load_tile(s, 11, BTFZ_ALL_COEFFICIENTS) == BTFZ_ERROR_IO);
    int resident = 1;
    REQUIRE(btfz_get_residency(s, 11, &resident, nullptr) == BTFZ_OK);
    CHECK(resident == 0);
    float rgb[3];
    CHECK(btfz_eval_sampled(s, 0, 0, 0, 0, rgb) == BTFZ_OK);  // tile 0 stays usable
    btfz_close(s);
    CHECK(btfz_open_memory_streaming(nullptr, 10, nullptr, &s) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_open_file_streaming((std::string(BTFZ_SOURCE_DIR) + "/no/such.btfz").c_str(), nullptr, &s) == BTFZ_ERROR_IO);
}

TEST_CASE("C API progressive loading: error falls with every coefficient prefix, the full prefix is the full decode") {
    const btfz::Material m = tiled_material(true);  // every patch keeps tau = 12 coefficients
    const std::vector<uint8_t> bytes = btfz::write_material_memory(m, small_tiles());
    btfz_file* whole = nullptr;
    REQUIRE(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &whole) == BTFZ_OK);
    btfz_file* s = nullptr;
    REQUIRE(btfz_open_memory_streaming(bytes.data(), bytes.size(), nullptr, &s) == BTFZ_OK);
    const btfz::Shape sh = m.shape();

    double last_error = HUGE_VAL;
    uint64_t last_bytes = 0;
    for (uint32_t n = 0; n <= 12; ++n) {
        for (uint32_t t = 0; t < 12; ++t) REQUIRE(btfz_load_tile(s, t, n) == BTFZ_OK);
        uint32_t prefix = 0;
        int resident = 0;
        REQUIRE(btfz_get_residency(s, 4, &resident, &prefix) == BTFZ_OK);
        CHECK(prefix == n);
        uint64_t held = 0;
        REQUIRE(btfz_resident_bytes(s, &held) == BTFZ_OK);
        CHECK(held == 3 * 3 * uint64_t(m.patch_count()) + 5 * 3 * uint64_t(m.patch_count()) * n);
        // Squared error in the normalised space over every element of every patch.
        double error = 0;
        for (uint32_t c = 0; c < 3; ++c)
            for (uint32_t y = 0; y < m.height; ++y)
                for (uint32_t x = 0; x < m.width; ++x)
                    for (uint32_t l = 0; l < sh.nL; ++l)
                        for (uint32_t v = 0; v < sh.nV; ++v) {
                            float a = 0, b = 0;
                            REQUIRE(btfz_eval_channel(s, c, x, y, l, v, &a) == BTFZ_OK);
                            REQUIRE(btfz_eval_channel(whole, c, x, y, l, v, &b) == BTFZ_OK);
                            error += double(a - b) * double(a - b);
                        }
        // With orthonormal dictionaries the error of a prefix is the energy of the dropped
        // coefficients (Parseval); the dictionaries are fp16-rounded, so only to about 1e-2.
        double dropped = 0;
        for (const auto& ch : m.channels)
            for (uint32_t p = 0; p < m.patch_count(); ++p)
                for (uint32_t q = n; q < 12; ++q) {
                    const double s2 = btfz::half_to_float(ch.values[size_t(p) * 12 + q]);
                    dropped += s2 * s2;
                }
        CHECK(error == Approx(dropped).epsilon(0.02).margin(1e-9));
        CHECK(held > last_bytes);
        CHECK(error < last_error);
        last_error = error;
        last_bytes = held;
        if (n == 12) CHECK(error == 0);  // bit-identical to the full decode
    }
    btfz_close(s);
    btfz_close(whole);
}

TEST_CASE("C API batch evaluation equals the single calls for any thread count") {
    const btfz::Material m = tiled_material(false);
    const std::vector<uint8_t> bytes = btfz::write_material_memory(m, small_tiles());
    btfz_file* f = nullptr;
    REQUIRE(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &f) == BTFZ_OK);
    std::mt19937 rng(3);
    std::vector<btfz_sample_query> sq(1000);
    std::vector<btfz_direction_query> dq(1000);
    for (size_t i = 0; i < sq.size(); ++i) {
        sq[i] = btfz_sample_query{uint32_t(rng() % 32), uint32_t(rng() % 18), uint32_t(rng() % 5), uint32_t(rng() % 4)};
        std::uniform_real_distribution<float> th(0.f, 1.5f), ph(-3.f, 3.f);
        dq[i] = btfz_direction_query{uint32_t(rng() % 32), uint32_t(rng() % 18), th(rng), ph(rng), th(rng), ph(rng)};
    }
    std::vector<float> one(3 * sq.size()), done(3 * dq.size());
    for (size_t i = 0; i < sq.size(); ++i) {
        REQUIRE(btfz_eval_sampled(f, sq[i].x, sq[i].y, sq[i].light, sq[i].view, &one[3 * i]) == BTFZ_OK);
        REQUIRE(btfz_eval_direction(f, dq[i].x, dq[i].y, dq[i].light_theta, dq[i].light_phi, dq[i].view_theta, dq[i].view_phi,
                                    &done[3 * i]) == BTFZ_OK);
    }
    for (uint32_t threads : {1u, 2u, 3u, 7u, 0u}) {
        std::vector<float> got(3 * sq.size(), -1.f), dgot(3 * dq.size(), -1.f);
        REQUIRE(btfz_eval_sampled_batch(f, sq.data(), sq.size(), got.data(), threads) == BTFZ_OK);
        REQUIRE(btfz_eval_direction_batch(f, dq.data(), dq.size(), dgot.data(), threads) == BTFZ_OK);
        CHECK(got == one);
        CHECK(dgot == done);
    }
    // The first bad query is named; NaN directions are refused.
    sq[417].light = 5;
    CHECK(btfz_eval_sampled_batch(f, sq.data(), sq.size(), one.data(), 2) == BTFZ_ERROR_ARGUMENT);
    CHECK(std::string(btfz_error_message()).find("query 417") != std::string::npos);
    dq[5].view_phi = std::nanf("");
    CHECK(btfz_eval_direction_batch(f, dq.data(), dq.size(), done.data(), 2) == BTFZ_ERROR_ARGUMENT);
    CHECK(std::string(btfz_error_message()).find("query 5") != std::string::npos);
    CHECK(btfz_eval_direction(f, 0, 0, std::nanf(""), 0, 0, 0, done.data()) == BTFZ_ERROR_ARGUMENT);
    CHECK(btfz_eval_sampled_batch(f, nullptr, 0, nullptr, 0) == BTFZ_OK);
    CHECK(btfz_eval_sampled_batch(f, nullptr, 3, one.data(), 0) == BTFZ_ERROR_ARGUMENT);
    btfz_close(f);

    // On a streaming handle a query in an absent tile fails the batch, naming the query.
    btfz_file* s = nullptr;
    REQUIRE(btfz_open_memory_streaming(bytes.data(), bytes.size(), nullptr, &s) == BTFZ_OK);
    REQUIRE(btfz_load_tile(s, 0, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    btfz_sample_query in_tile[2] = {{1, 1, 0, 0}, {30, 17, 0, 0}};
    float out[6];
    CHECK(btfz_eval_sampled_batch(s, in_tile, 1, out, 0) == BTFZ_OK);
    CHECK(btfz_eval_sampled_batch(s, in_tile, 2, out, 0) == BTFZ_ERROR_NOT_RESIDENT);
    CHECK(std::string(btfz_error_message()).find("query 1") != std::string::npos);
    btfz_close(s);
}

TEST_CASE("C API streaming from a file resolves an external ensemble, from memory it cannot") {
    const std::string path = std::string(BTFZ_SOURCE_DIR) + "/spec/conformance/files/valid_external.btfz";
    btfz_file* s = nullptr;
    btfz_file* whole = nullptr;
    REQUIRE(btfz_open_file_streaming(path.c_str(), nullptr, &s) == BTFZ_OK);
    REQUIRE(btfz_open_file(path.c_str(), nullptr, &whole) == BTFZ_OK);
    uint32_t tiles = 0;
    REQUIRE(btfz_tile_count(s, &tiles) == BTFZ_OK);
    for (uint32_t t = 0; t < tiles; ++t) REQUIRE(btfz_load_tile(s, t, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
    btfz_info in;
    REQUIRE(btfz_get_info(whole, &in) == BTFZ_OK);
    for (uint32_t y = 0; y < in.height; ++y)
        for (uint32_t x = 0; x < in.width; ++x) {
            float a[3], b[3];
            REQUIRE(btfz_eval_direction(s, x, y, 0.4f, 0.3f, 0.9f, 2.f, a) == BTFZ_OK);
            REQUIRE(btfz_eval_direction(whole, x, y, 0.4f, 0.3f, 0.9f, 2.f, b) == BTFZ_OK);
            for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
        }
    btfz_close(s);
    btfz_close(whole);
    std::ifstream in_file(path, std::ios::binary);
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in_file)), std::istreambuf_iterator<char>());
    REQUIRE(!bytes.empty());
    CHECK(btfz_open_memory_streaming(bytes.data(), bytes.size(), nullptr, &s) == BTFZ_ERROR_ENSEMBLE);
    CHECK(s == nullptr);
}
