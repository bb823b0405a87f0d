// import-sparsebtf on the published carpet07 release (skipped without shared/): every coefficient and
// membership kept, the model's within-patch order, and a decoded U texel equal to the formula.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "btfz/colour.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/sparsebtf_import.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "test_helpers.hpp"

using namespace btfz;
using namespace btfz::io;
using btfz_test::have_shared;
using btfz_test::shared_data;

namespace {
// X[i1,i2,l,v] = sum over kept s of s * U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4] (SparseBTF supplement, spec section 8.1),
// straight from the release files in their stored order.
double formula(const Ensemble& e, const ReleaseCoefficients& rc, uint32_t x, uint32_t y, uint32_t l, uint32_t v) {
    const uint32_t p = x / 10 + 40 * (y / 10), i1 = x % 10, i2 = y % 10;
    uint64_t first = 0;
    for (uint32_t q = 0; q < p; ++q) first += rc.counts[q];
    const uint32_t k = rc.membership[p];
    double sum = 0;
    for (uint64_t c = first; c < first + rc.counts[p]; ++c) {
        uint32_t loc = rc.locations[c];
        const uint32_t l1 = loc % 10; loc /= 10;
        const uint32_t l2 = loc % 10; loc /= 10;
        const uint32_t l3 = loc % 151, l4 = loc / 151;
        sum += double(half_to_float(rc.values[c])) * e.at(0, k, i1, l1) * e.at(1, k, i2, l2) * e.at(2, k, l, l3) *
               e.at(3, k, v, l4);
    }
    return sum;
}
}  // namespace

TEST_CASE("import-sparsebtf: carpet07 keeps every coefficient and decoded U equals the formula", "[io][import]") {
    if (!have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    const SparseBtfImport r = import_sparsebtf_release(shared_data("dictionaries"), shared_data("carpet07"), "carpet07",
                                                       shared_data("bonn_angles.bin"));
    const Material& m = r.material;
    CHECK(r.absent == std::vector<char>{'Y'});
    REQUIRE(m.channels.size() == 2);
    CHECK(m.channels[0].name == 'U');
    CHECK(m.channels[1].name == 'V');
    CHECK(m.width == 400);
    CHECK(m.patch_count() == 1600);
    CHECK(m.pre.normalize);

    const auto dir = btfz_test::scratch("import");
    const std::string path = (dir / "carpet07.btfz").string();
    write_material(path, m);
    const Material back = read_material(path);
    REQUIRE(back.channels.size() == 2);

    for (int c = 0; c < 2; ++c) {
        const char name = "UV"[c];
        INFO("channel " << name);
        const auto rc = read_release_coefficients(shared_data(std::string("carpet07/Coeffs_BTF_carpet07_1e-05_") + name + ".bin"));
        for (const SparseChannel* ch : {&m.channels[c], &back.channels[c]}) {
            CHECK(ch->membership == rc.membership);
            CHECK(ch->counts == rc.counts);
            CHECK(ch->tau == 64);
            CHECK(ch->epsilon == Approx(1e-5));
            REQUIRE(ch->locations.size() == rc.locations.size());
            uint64_t first = 0;
            bool same_sets = true, ordered = true;
            for (uint32_t p = 0; p < 1600; ++p) {
                std::map<uint32_t, uint16_t> a, b;
                for (uint64_t i = first; i < first + rc.counts[p]; ++i) {
                    a[rc.locations[i]] = rc.values[i];
                    b[ch->locations[i]] = ch->values[i];
                    if (i > first) {
                        const float prev = std::abs(half_to_float(ch->values[i - 1])), cur = std::abs(half_to_float(ch->values[i]));
                        ordered &= prev > cur || (prev == cur && ch->locations[i - 1] < ch->locations[i]);
                    }
                }
                same_sets &= a == b && a.size() == rc.counts[p];
                first += rc.counts[p];
            }
            CHECK(same_sets);
            CHECK(ordered);
        }
        // Dictionaries survive the file exactly (fp16 in, fp16 stored).
        const Ensemble e = read_release_dictionaries(shared_data(std::string("dictionaries/DictEnsOrth4D") + name + ".bin"));
        for (int j = 0; j < 4; ++j) CHECK(back.channels[c].ensemble.mode[j] == e.mode[j]);

        const Evaluator ev(back);
        for (auto [x, y, l, v] : {std::array<uint32_t, 4>{0, 0, 0, 0}, {123, 257, 17, 90}, {399, 399, 150, 150}, {55, 301, 140, 3}}) {
            const double want = formula(e, rc, x, y, l, v);
            CHECK(ev.value(size_t(c), x, y, l, v) == Approx(want).epsilon(1e-4).margin(1e-5));
            const uint32_t j = l + 151 * v;
            CHECK(denormalize(back.pre, j, ev.value(size_t(c), x, y, l, v)) == Approx(back.pre.mean[j] + back.pre.stddev[j] * want).epsilon(1e-4).margin(1e-5));
        }
        CHECK_FALSE(ev.has_rgb());
    }
}

TEST_CASE("import-sparsebtf: missing inputs are named", "[io][import][bad]") {
    if (!have_shared()) { WARN("skipped: " << BTFZ_SHARED_DIR << " not present"); return; }
    CHECK_THROWS_WITH(import_sparsebtf_release(shared_data("dictionaries"), shared_data("carpet07"), "carpet08",
                                               shared_data("bonn_angles.bin")),
                      Catch::Contains("carpet08") && Catch::Contains("no Coeffs_BTF"));
    CHECK_THROWS_WITH(import_sparsebtf_release(shared_data("carpet07"), shared_data("carpet07"), "carpet07",
                                               shared_data("bonn_angles.bin")),
                      Catch::Contains("DictEnsOrth4DU.bin"));
    CHECK_THROWS_WITH(import_sparsebtf_release(shared_data("dictionaries"), shared_data("carpet07"), "carpet07",
                                               shared_data("xyz_loc.bin")),
                      Catch::Contains("xyz_loc.bin"));
}
