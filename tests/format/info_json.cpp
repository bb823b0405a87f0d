// `btfz info --json`: a material's settings and an ensemble's training metadata are JSON values when
// their text is JSON and strings otherwise (spec 11.1), and the report is valid JSON either way.
// The report is read back with the io library's parser (compiled in here: format cannot link io),
// which shares no code with format's validity checker.
#include <catch2/catch.hpp>

#include "../../format/src/json_valid.hpp"
#include "../../io/src/json.cpp"
#include "btfz/info.hpp"
#include "format/support.hpp"

using namespace btfz;
namespace pj = btfz::io::json;

namespace {
pj::Value info_of_material(const std::string& settings) {
    Material m = test::random_material(test::Params{}, 3);
    m.settings = settings;
    const std::vector<uint8_t> f = write_material_memory(m);
    return pj::parse(info_json_memory(f.data(), f.size()), "info --json");
}
pj::Value info_of_ensemble(const std::string& training) {
    EnsembleSet e = test::ensemble_of(test::random_material(test::Params{}, 4));
    e.training_json = training;
    const std::vector<uint8_t> f = write_ensemble_memory(e);
    return pj::parse(info_json_memory(f.data(), f.size()), "info --json");
}
}  // namespace

TEST_CASE("info json: the validity checker follows RFC 8259") {
    for (const char* ok : {"{}", "[]", " {\"a\": [1, -2.5e3, 0.0, 1E+2, true, false, null, \"x\\n\\u00e9\\\"\"], \"b\": {}}\n", "0", "-0",
                           "\"caf\xC3\xA9 \xF0\x9F\x98\x80\"", "[[[]]]", "\t[1,\r\n2]"})
        CHECK(json::valid(ok));
    for (const char* bad : {"", " ", "{", "{\"a\": 1", "{\"a\": 1,}", "[1,]", "{'a': 1}", "{a: 1}", "NaN", "[Infinity]", "01", "1.", ".5",
                            "-", "1e", "+1", "tru", "nul", "\"\\x\"", "\"\\u12\"", "\"abc", "{\"a\" 1}", "[1 2]", "{} {}", "{}x",
                            "\"tab\there\"", "\"\xFF\"", "\"\xC0\x80\"", "\"\xED\xA0\x80\"", "\"\xF4\x90\x80\x80\"", "\"\xE2\x82\""})
        CHECK_FALSE(json::valid(bad));
    // Nesting deeper than the bound is refused, not followed down the stack.
    CHECK(json::valid(std::string(json::Validator::kMaxDepth, '[') + std::string(json::Validator::kMaxDepth, ']')));
    CHECK_FALSE(json::valid(std::string(json::Validator::kMaxDepth + 1, '[') + std::string(json::Validator::kMaxDepth + 1, ']')));
    CHECK_FALSE(json::valid(std::string(1000000, '[')));
}

TEST_CASE("info json: settings that are JSON come out as a JSON object") {
    const pj::Value v = info_of_material("{\"tau\": [3, 4], \"log\": true, \"name\": \"caf\\u00e9\", \"nested\": {\"k\": null}}");
    const pj::Value* s = v.find("settings");
    REQUIRE(s != nullptr);
    REQUIRE(s->type == pj::Value::Object);
    const pj::Value* tau = s->find("tau");
    REQUIRE(tau != nullptr);
    REQUIRE(tau->type == pj::Value::Array);
    REQUIRE(tau->arr.size() == 2);
    CHECK(tau->arr[1].num == 4);
    CHECK(s->find("log")->b);
    CHECK(s->find("name")->str == "caf\xC3\xA9");
    CHECK(s->find("nested")->find("k")->type == pj::Value::Null);
    CHECK(v.find("writer")->str == "btfz test");
}

TEST_CASE("info json: settings that are not JSON come out as the string they are") {
    for (const std::string& text : {std::string("tau=3 log=yes"), std::string("{\"a\": 1"), std::string("{\"a\": 1}}"),
                                    std::string("line one\nline \"two\"\t\\"), std::string(""), std::string(5000, '[')}) {
        INFO(text.substr(0, 40));
        const pj::Value v = info_of_material(text);
        const pj::Value* s = v.find("settings");
        REQUIRE(s != nullptr);
        REQUIRE(s->type == pj::Value::String);
        CHECK(s->str == text);
    }
    // Invalid UTF-8 inside an otherwise JSON text (warning 5011): a string, the byte as U+FFFD.
    const pj::Value v = info_of_material("{\"a\": \"x\xFFy\"}");
    REQUIRE(v.find("settings")->type == pj::Value::String);
    CHECK(v.find("settings")->str == "{\"a\": \"x\xEF\xBF\xBDy\"}");
}

TEST_CASE("info json: long training metadata stays valid JSON and comes out as an object") {
    std::string t = "{\"patches\": 2880, \"per_round\": [";
    for (int i = 0; i < 200; ++i) t += std::string(i ? ", " : "") + "{\"round\": " + std::to_string(i) + ", \"error\": 0.125, \"note\": \"r\\\"" + std::to_string(i) + "\"}";
    t += "]}\n";
    REQUIRE(t.size() > 8000);
    const pj::Value v = info_of_ensemble(t);
    const pj::Value* tj = v.find("training_json");
    REQUIRE(tj != nullptr);
    REQUIRE(tj->type == pj::Value::Object);
    CHECK(tj->find("patches")->num == 2880);
    REQUIRE(tj->find("per_round")->arr.size() == 200);
    CHECK(tj->find("per_round")->arr[199].find("note")->str == "r\"199");
    CHECK(v.find("kind")->str == "ensemble");
    REQUIRE(v.find("chunks") != nullptr);  // the report goes on past the metadata

    // Long text that is not JSON (cut off): a string holding all of it.
    const std::string cut = t.substr(0, 6000);
    const pj::Value w = info_of_ensemble(cut);
    REQUIRE(w.find("training_json")->type == pj::Value::String);
    CHECK(w.find("training_json")->str == cut);
    // No trai chunk: an empty string.
    CHECK(info_of_ensemble("").find("training_json")->str.empty());
}
