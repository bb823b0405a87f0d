// The C API: distinct return codes per failure kind (on the conformance files), and the same
// values as the C++ evaluator.
#include <catch2/catch.hpp>

#include <cstring>

#include "btfz/btfz.h"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/half.hpp"
#include "btfz/layout.hpp"
#include "joint_decode_support.hpp"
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

// ---- The joint angular kind (spec 6.9) ----

// Whether this build's container writes and reads joint files: the reader/writer side defines
// btfz::layout::kVersionMinorJoint (= 2). Until it does, unqualified lookup inside btfz::layout
// falls through to the fallback below (-1) and the file-based joint tests only report that they
// wait for it; afterwards they run in full.
namespace joint_probe { constexpr int kVersionMinorJoint = -1; }
namespace btfz { namespace layout { namespace probe_scope {
using namespace ::joint_probe;
constexpr bool kContainerHasJoint = int(kVersionMinorJoint) >= 0;
}}}  // namespace btfz::layout::probe_scope

namespace {
btfz::Material joint_material(uint32_t r, uint32_t seed) {
    btfz::test::Params p;
    p.width = 21; p.height = 14; p.m1 = 4; p.m2 = 3; p.nL = 5; p.nV = 4; p.K = 3; p.tau = 30;
    btfz::Material m = btfz::test::random_material(p, seed);
    btfz::test::make_joint(m, r, seed + 1);
    return m;
}
}  // namespace

TEST_CASE("C API joint rank of separable files is 0") {
    for (const char* name : {"valid_tiny", "valid_layered", "valid_external"}) {
        btfz_file* f = nullptr;
        REQUIRE(btfz_open_file(conformance(name).c_str(), nullptr, &f) == BTFZ_OK);
        btfz_info in;
        REQUIRE(btfz_get_info(f, &in) == BTFZ_OK);
        for (uint32_t c = 0; c < in.channel_count; ++c) {
            uint32_t r = 99;
            CHECK(btfz_get_joint_rank(f, c, &r) == BTFZ_OK);
            CHECK(r == 0);
        }
        uint32_t r = 99;
        CHECK(btfz_get_joint_rank(f, in.channel_count, &r) == BTFZ_ERROR_ARGUMENT);  // channel out of range
        CHECK(r == 99);
        CHECK(btfz_get_joint_rank(f, 0, nullptr) == BTFZ_ERROR_ARGUMENT);
        btfz_close(f);
    }
    uint32_t r;
    CHECK(btfz_get_joint_rank(nullptr, 0, &r) == BTFZ_ERROR_ARGUMENT);
}

TEST_CASE("GPU words of a joint material: joint rank word, DICJ dictionary block") {
    const btfz::Material m = joint_material(7, 300);
    const std::vector<uint32_t> w = btfz::pack_gpu_material(m);
    const uint32_t A = 20, K = 3;
    for (uint32_t s = 0; s < 3; ++s) {
        const uint32_t base = btfz::kGpuChannelBase + BTFZ_GPU_CHANNEL_STRIDE * s;
        CHECK(w[base + btfz::kChPresent] == 1);
        CHECK(w[base + btfz::kChJointRank] == 7);
        // Modes 1, 2, then J: J(k)[j, a] at half K (m1^2 + m2^2) + k A r + a A + j.
        const uint32_t dict = w[base + btfz::kChDict];
        CHECK(w[base + btfz::kChOffsets] - dict == (K * (16 + 9 + A * 7) + 1) / 2);
        const uint32_t k = 2, a = 5, j = 13, h = K * (16 + 9) + k * A * 7 + a * A + j;
        const uint16_t bits = uint16_t(w[dict + h / 2] >> (16 * (h % 2)));
        CHECK(btfz::half_to_float(bits) == m.channels[s].ensemble.at(2, k, j, a));
    }
    // A separable material keeps the word 0.
    const std::vector<uint32_t> sep = btfz::pack_gpu_material(btfz::test::random_material({}, 301));
    CHECK(sep[btfz::kGpuChannelBase + btfz::kChJointRank] == 0);
    // A basis of the wrong size is refused, not read past.
    btfz::Material bad = m;
    bad.channels[1].ensemble.mode[2].resize(bad.channels[1].ensemble.mode[2].size() - 1);
    CHECK_THROWS_WITH(btfz::pack_gpu_material(bad), Catch::Contains("channel U mode 3"));
    // A location of the separable core is outside the joint core m1 m2 r = 84.
    btfz::Material far = m;
    far.channels[2].locations[0] = 84;
    CHECK_THROWS_WITH(btfz::pack_gpu_material(far), Catch::Contains("location 84 outside the core of 84 elements"));
}

TEST_CASE("C API on joint files: rank, dictionary, single and batch evaluation bit for bit, GPU words") {
    if (!btfz::layout::probe_scope::kContainerHasJoint) {
        WARN("the container side of the joint kind (DICJ, minor 2) is not in this build: joint files cannot be written yet");
        return;
    }
    for (const auto enc : {btfz::StreamEncoding::Plain, btfz::StreamEncoding::Layered}) {
        const uint32_t r = enc == btfz::StreamEncoding::Plain ? 9u : 20u;  // r = nL nV: the full rank
        const btfz::Material m = joint_material(r, 310 + r);
        btfz::WriteOptions o;
        o.streams = enc;
        o.tile_patches_x = 2;
        o.tile_patches_y = 2;
        const std::vector<uint8_t> bytes = btfz::write_material_memory(m, o);
        btfz_file* f = nullptr;
        REQUIRE(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &f) == BTFZ_OK);
        uint32_t rank = 0;
        for (uint32_t c = 0; c < 3; ++c) {
            REQUIRE(btfz_get_joint_rank(f, c, &rank) == BTFZ_OK);
            CHECK(rank == r);
        }
        const uint16_t* d;
        uint64_t n;
        REQUIRE(btfz_get_dictionary(f, 0, &d, &n) == BTFZ_OK);
        CHECK(n == 3ull * (16 + 9 + 20 * r));
        CHECK(n == m.channels[0].ensemble.element_count());
        CHECK(btfz::half_to_float(d[3 * 25 + 20 * r + 7]) == m.channels[0].ensemble.at(2, 1, 7, 0));

        const btfz::Evaluator ev(m);
        std::mt19937 rng(5);
        std::vector<btfz_sample_query> sq(300);
        std::vector<btfz_direction_query> dq(300);
        for (size_t i = 0; i < sq.size(); ++i) {
            sq[i] = {uint32_t(rng() % 21), uint32_t(rng() % 14), uint32_t(rng() % 5), uint32_t(rng() % 4)};
            dq[i] = {uint32_t(rng() % 21), uint32_t(rng() % 14), float(rng() % 150) / 100.f, float(rng() % 628) / 100.f - 3.14f,
                     float(rng() % 150) / 100.f, float(rng() % 628) / 100.f - 3.14f};
        }
        std::vector<float> sb(3 * sq.size()), db(3 * dq.size());
        REQUIRE(btfz_eval_sampled_batch(f, sq.data(), sq.size(), sb.data(), 2) == BTFZ_OK);
        REQUIRE(btfz_eval_direction_batch(f, dq.data(), dq.size(), db.data(), 2) == BTFZ_OK);
        for (size_t i = 0; i < sq.size(); ++i) {
            float a[3], b[3], c[3];
            REQUIRE(btfz_eval_sampled(f, sq[i].x, sq[i].y, sq[i].light, sq[i].view, a) == BTFZ_OK);
            ev.rgb(sq[i].x, sq[i].y, sq[i].light, sq[i].view, c);
            for (int k = 0; k < 3; ++k) {
                REQUIRE(a[k] == sb[3 * i + k]);
                REQUIRE(a[k] == c[k]);
            }
            const auto& q = dq[i];
            REQUIRE(btfz_eval_direction(f, q.x, q.y, q.light_theta, q.light_phi, q.view_theta, q.view_phi, b) == BTFZ_OK);
            ev.rgb_at(q.x, q.y, {q.light_theta, q.light_phi}, {q.view_theta, q.view_phi}, c);
            for (int k = 0; k < 3; ++k) {
                REQUIRE(b[k] == db[3 * i + k]);
                REQUIRE(b[k] == c[k]);
            }
            float value;
            REQUIRE(btfz_eval_channel(f, uint32_t(i % 3), sq[i].x, sq[i].y, sq[i].light, sq[i].view, &value) == BTFZ_OK);
            REQUIRE(value == ev.value(i % 3, sq[i].x, sq[i].y, sq[i].light, sq[i].view));
            REQUIRE(double(value) == Approx(btfz::test::joint_direct_sum(m, i % 3, sq[i].x, sq[i].y, sq[i].light, sq[i].view))
                                         .epsilon(1e-5).margin(1e-5));
        }
        const uint32_t* words;
        uint64_t count;
        REQUIRE(btfz_get_gpu_words(f, &words, &count) == BTFZ_OK);
        CHECK(std::vector<uint32_t>(words, words + count) == btfz::pack_gpu_material(m));
        btfz_close(f);

        // Streaming handle: every tile loaded, the same values.
        btfz_file* s = nullptr;
        REQUIRE(btfz_open_memory_streaming(bytes.data(), bytes.size(), nullptr, &s) == BTFZ_OK);
        REQUIRE(btfz_get_joint_rank(s, 2, &rank) == BTFZ_OK);
        CHECK(rank == r);
        uint32_t tiles = 0;
        REQUIRE(btfz_tile_count(s, &tiles) == BTFZ_OK);
        for (uint32_t t = 0; t < tiles; ++t) REQUIRE(btfz_load_tile(s, t, BTFZ_ALL_COEFFICIENTS) == BTFZ_OK);
        std::vector<float> sb2(3 * sq.size());
        REQUIRE(btfz_eval_sampled_batch(s, sq.data(), sq.size(), sb2.data(), 1) == BTFZ_OK);
        CHECK(sb2 == sb);
        btfz_close(s);
    }
}
