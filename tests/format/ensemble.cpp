// Ensemble-only files and materials that name them by content hash.
#include <catch2/catch.hpp>

#include <filesystem>

#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "support.hpp"

using namespace btfz;
namespace fs = std::filesystem;

TEST_CASE("ensemble file round trip with training metadata") {
    const Material m = test::random_material({}, 21);
    const EnsembleSet e = test::ensemble_of(m);
    const std::string dir = test::temp_dir("ensemble");
    write_ensemble(dir + "/e.btfz", e);
    const EnsembleSet r = read_ensemble(dir + "/e.btfz");
    REQUIRE(r.training_json == e.training_json);
    REQUIRE(r.channels.size() == 3);
    for (size_t c = 0; c < 3; ++c) {
        REQUIRE(r.channels[c].name == e.channels[c].name);
        REQUIRE(r.channels[c].tau == e.channels[c].tau);
        for (int j = 0; j < 4; ++j) REQUIRE(r.channels[c].ensemble.mode[j] == e.channels[c].ensemble.mode[j]);
    }
    // The hash names content, not bytes: compression does not change it, training metadata neither.
    WriteOptions raw;
    raw.compress = false;
    EnsembleSet other_meta = e;
    other_meta.training_json = "{}";
    write_ensemble(dir + "/raw.btfz", other_meta, raw);
    REQUIRE(ensemble_file_hash(dir + "/raw.btfz") == ensemble_file_hash(dir + "/e.btfz"));
    REQUIRE_THROWS_AS(read_material(dir + "/e.btfz"), FormatError);
}

TEST_CASE("a material names its ensemble by hash and is resolved from its folder") {
    const Material m = test::random_material({}, 22);
    const std::string dir = test::temp_dir("external");
    write_ensemble(dir + "/shared.btfz", test::ensemble_of(m));
    WriteOptions o;
    o.external_ensemble = dir + "/shared.btfz";
    write_material(dir + "/m.btfz", m, o);
    const auto embedded = write_material_memory(m);
    REQUIRE(fs::file_size(dir + "/m.btfz") < embedded.size());

    Material r = read_material(dir + "/m.btfz");
    REQUIRE(r.channels[1].ensemble.mode[2] == m.channels[1].ensemble.mode[2]);
    REQUIRE(r.channels[1].values == m.channels[1].values);
    REQUIRE(validate_file(dir + "/m.btfz").valid());

    // Renamed: found by scanning the folder and matching the hash.
    fs::rename(dir + "/shared.btfz", dir + "/renamed.btfz");
    REQUIRE(read_material(dir + "/m.btfz").channels[0].ensemble.mode[0] == m.channels[0].ensemble.mode[0]);

    // Another ensemble under the recorded name does not match the hash.
    write_ensemble(dir + "/shared.btfz", test::ensemble_of(test::random_material({}, 23)));
    fs::remove(dir + "/renamed.btfz");
    try {
        read_material(dir + "/m.btfz");
        FAIL();
    } catch (const FormatError& e) {
        REQUIRE(e.kind == ErrorKind::MissingEnsemble);
        REQUIRE(e.issue_id == issue::kEnsembleNotFound);
    }
    const ValidationResult v = validate_file(dir + "/m.btfz");
    REQUIRE(v.valid());  // a missing ensemble is a warning for the validator
    REQUIRE(v.messages.size() == 1);
    REQUIRE(v.messages[0].id == issue::kEnsembleNotFound);

    // The writer refuses an ensemble the material was not encoded with.
    o.external_ensemble = dir + "/shared.btfz";
    REQUIRE_THROWS_AS(write_material(dir + "/m2.btfz", m, o), std::invalid_argument);
}
