// The storage formula against the numbers of the SparseBTF supplement, section 3.
#include <catch2/catch.hpp>

#include "btfz/format.hpp"

TEST_CASE("storage formula gives the supplement's 10,316,896 bytes for SparseBTF (32)") {
    const btfz::Shape s{10, 10, 151, 151};
    CHECK(btfz::storage_formula_bytes(1600, s, 8, {885, 64, 64}) == 10316896u);
    // 8000 (tau_Y + tau_U + tau_V) + 14400 coefficient bytes, 2,198,496 dictionary bytes.
    const btfz::StorageTerms y = btfz::storage_formula_channel(1600, s, 8, 885);
    CHECK(y.membership == 1600);
    CHECK(y.counts == 3200);
    CHECK(y.locations == 3 * 1600 * 885);
    CHECK(y.values == 2 * 1600 * 885);
    CHECK(3 * y.dictionary == 2198496u);
    CHECK(btfz::storage_formula_bytes(1600, s, 8, {0, 0, 0}) == 2212896u);
}
