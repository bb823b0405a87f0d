// The release readers against the published carpet07 files (skipped without shared/) and against
// small malformed files.
#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "btfz/half.hpp"
#include "btfz/io/source.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "test_helpers.hpp"

using namespace btfz;
using namespace btfz::io;
using btfz_test::have_shared;
using btfz_test::shared_data;

TEST_CASE("release dictionaries: shape inferred, near-orthonormal", "[io][release]") {
    if (!have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const Ensemble e = read_release_dictionaries(shared_data("dictionaries/DictEnsOrth4DU.bin"));
    CHECK(e.K == 8);
    CHECK(e.shape == Shape{10, 10, 151, 151});
    // Measured on the published release: fp16 dictionaries deviate from orthonormality by up to 6e-4.
    double worst = 0;
    for (int j = 0; j < 4; ++j) {
        const uint32_t n = e.shape.dim(j);
        for (uint32_t k = 0; k < 7; ++k)  // dictionary 7 is unused in U
            for (uint32_t a = 0; a < n; a += (j < 2 ? 1 : 15))
                for (uint32_t b = 0; b < n; ++b) {
                    double d = 0;
                    for (uint32_t r = 0; r < n; ++r) d += double(e.at(j, k, r, a)) * e.at(j, k, r, b);
                    worst = std::max(worst, std::abs(d - (a == b ? 1.0 : 0.0)));
                }
    }
    CHECK(worst < 1e-3);
    CHECK(worst > 1e-5);  // fp16 rounding is visible: we really read the stored halves
}

TEST_CASE("release coefficients: carpet07 U", "[io][release]") {
    if (!have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const auto rc = read_release_coefficients(shared_data("carpet07/Coeffs_BTF_carpet07_1e-05_U.bin"));
    CHECK(rc.shape == Shape{10, 10, 151, 151});
    REQUIRE(rc.counts.size() == 1600);
    REQUIRE(rc.locations.size() == 1600u * 64);
    for (auto c : rc.counts) CHECK(c == 64);
    std::set<int> used(rc.membership.begin(), rc.membership.end());
    CHECK(used.count(7) == 0);  // dictionary 7 is unused in U
    // First stored LNZ quadruple of the file is (5, 1, 3, 1).
    CHECK(rc.locations[0] == rc.shape.index(5, 1, 3, 1));
    // Locations are distinct within a patch.
    for (uint32_t p = 0; p < 1600; p += 97) {
        std::set<uint32_t> s(rc.locations.begin() + p * 64, rc.locations.begin() + p * 64 + 64);
        CHECK(s.size() == 64);
    }
}

TEST_CASE("release mean/std and angles", "[io][release]") {
    if (!have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const Preprocess pre = read_release_mean_std(shared_data("carpet07/carpet07_mean_std.bin"), 151, 151);
    REQUIRE(pre.mean.size() == 22801);
    CHECK(pre.mean[0] == Approx(-0.825301468372345));
    CHECK(pre.stddev[0] == Approx(1.1913155317306519));
    CHECK(pre.log);
    CHECK(pre.yuv);
    CHECK(pre.normalize);
    CHECK_THROWS_WITH(read_release_mean_std(shared_data("carpet07/carpet07_mean_std.bin"), 151, 150),
                      Catch::Contains("mean_std.bin") && Catch::Contains("nL x nV"));

    const auto a = read_release_angles(shared_data("bonn_angles.bin"));
    const auto u = ubo2014_directions();
    REQUIRE(a.size() == 151);
    REQUIRE(u.size() == 151);
    for (size_t i = 0; i < 151; ++i) {
        CHECK(a[i].theta == Approx(u[i].theta).margin(1e-5));
        // phi agrees modulo 2 pi (both in (-pi, pi], but the zenith's phi is arbitrary)
        if (u[i].theta > 0) CHECK(std::remainder(a[i].phi - u[i].phi, 2 * M_PI) == Approx(0).margin(1e-5));
    }
}

TEST_CASE("release coefficients: malformed files are rejected with the file named", "[io][release]") {
    const auto dir = btfz_test::scratch("release_bad");
    // 2 patches, shape 2x2x3x3, counts 1 and 2.
    auto make = [](uint16_t member0, uint16_t count1, uint16_t l3) {
        btfz_test::Bytes b;
        for (uint16_t d : {2, 2, 3, 3}) b.put(d);
        const uint16_t lnz[3][4] = {{0, 1, 2, 0}, {1, 1, l3, 2}, {0, 0, 0, 0}};
        for (auto& q : lnz) for (uint16_t x : q) b.put(x);
        b.put(member0).put(uint16_t(1));
        b.put(uint16_t(1)).put(count1);
        for (float v : {0.5f, -0.25f, 2.f}) b.put(float_to_half(v));
        return b.b;
    };
    const auto good = dir / "good.bin";
    btfz_test::write_bytes(good, make(0, 2, 1));
    const auto rc = read_release_coefficients(good.string(), 8, 2);
    CHECK(rc.locations == std::vector<uint32_t>{uint32_t(rc.shape.index(0, 1, 2, 0)), uint32_t(rc.shape.index(1, 1, 1, 2)), 0});
    CHECK(half_to_float(rc.values[1]) == -0.25f);

    btfz_test::write_bytes(dir / "member.bin", make(8, 2, 1));
    CHECK_THROWS_WITH(read_release_coefficients((dir / "member.bin").string(), 8, 2),
                      Catch::Contains("member.bin") && Catch::Contains("membership 8"));
    btfz_test::write_bytes(dir / "count.bin", make(0, 3, 1));
    CHECK_THROWS_WITH(read_release_coefficients((dir / "count.bin").string(), 8, 2), Catch::Contains("counts sum"));
    btfz_test::write_bytes(dir / "range.bin", make(0, 2, 3));
    CHECK_THROWS_WITH(read_release_coefficients((dir / "range.bin").string(), 8, 2), Catch::Contains("l3 = 3"));
    auto t = make(0, 2, 1);
    t.pop_back();
    btfz_test::write_bytes(dir / "trunc.bin", t);
    CHECK_THROWS_WITH(read_release_coefficients((dir / "trunc.bin").string(), 8, 2), Catch::Contains("trunc.bin"));
    CHECK_THROWS_WITH(read_release_coefficients((dir / "missing.bin").string()), Catch::Contains("cannot open"));
}
