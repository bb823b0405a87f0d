// Image folders: round trip through write_image_folder, and every kind of bad folder.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "btfz/io/exr.hpp"
#include "btfz/io/image_folder.hpp"
#include "btfz/io/source.hpp"
#include "test_helpers.hpp"

using namespace btfz;
using namespace btfz::io;
namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
    std::ifstream f(p);
    return std::string(std::istreambuf_iterator<char>(f), {});
}
void spit(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }
void replace(std::string& s, const std::string& a, const std::string& b) {
    const size_t i = s.find(a);
    REQUIRE(i != std::string::npos);
    s.replace(i, a.size(), b);
}
}  // namespace

TEST_CASE("image folder: round trip is exact", "[io][images]") {
    const auto dir = btfz_test::scratch("images_rt") / "fabric";
    const auto src = open_source("synth:fabric,size=13x11,sampling=rings:2,seed=4");
    write_image_folder(*src, dir.string());
    CHECK(fs::exists(dir / "btfz-images.json"));
    CHECK(fs::exists(dir / "l006_v006.exr"));
    CHECK_THROWS_WITH(write_image_folder(*src, dir.string()), Catch::Contains("already exists"));
    const auto back = open_source(dir.string());
    REQUIRE(back->width() == 13);
    REQUIRE(back->height() == 11);
    REQUIRE(back->lights().size() == 7);
    for (size_t i = 0; i < 7; ++i) {
        CHECK(back->lights()[i].theta == src->lights()[i].theta);
        CHECK(back->views()[i].phi == src->views()[i].phi);
    }
    const size_t n = 3 * 49 * 10 * 10;
    std::vector<float> a(n), b(n);
    for (auto [x0, y0] : {std::pair<int64_t, int64_t>{0, 0}, {10, 10}, {-4, 3}}) {
        src->read_rgb(x0, y0, 10, 10, a.data());
        back->read_rgb(x0, y0, 10, 10, b.data());
        CHECK(a == b);
    }
}

TEST_CASE("image folder: bad folders are rejected naming the file and key", "[io][images][bad]") {
    const auto root = btfz_test::scratch("images_bad");
    const auto src = open_source("synth:leather,size=8x6,sampling=rings:2");
    const auto good = root / "good";
    write_image_folder(*src, good.string());
    const std::string index = slurp(good / "btfz-images.json");
    int n = 0;
    auto variant = [&](auto&& edit) {
        const auto d = root / ("v" + std::to_string(n++));
        fs::copy(good, d);
        edit(d);
        return d.string();
    };
    // An image of the wrong size.
    auto d = variant([&](const fs::path& p) {
        ExrImage img{4, 4, {"R", "G", "B"}, std::vector<float>(48, 0.5f)};
        fs::remove(p / "l002_v003.exr");
        write_exr((p / "l002_v003.exr").string(), img);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("l002_v003.exr") && Catch::Contains("4x4") && Catch::Contains("8x6"));
    // A missing image.
    d = variant([&](const fs::path& p) { fs::remove(p / "l001_v000.exr"); });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("l001_v000.exr") && Catch::Contains("missing image"));
    // A pair with no image, a pair listed twice.
    d = variant([&](const fs::path& p) {
        std::string s = index;
        replace(s, "\"file\": \"l003_v001.exr\"", "\"file\": \"l004_v001.exr\"");
        replace(s, "{\"light\": 4, \"view\": 1, \"file\": \"l004_v001.exr\"}", "{\"light\": 3, \"view\": 1, \"file\": \"l004_v001.exr\"}");
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("btfz-images.json") && Catch::Contains("listed twice"));
    d = variant([&](const fs::path& p) {
        std::string s = index;
        replace(s, "    {\"light\": 0, \"view\": 0, \"file\": \"l000_v000.exr\"},\n", "");
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("no image for light 0 / view 0"));
    // Directions: a duplicate, one below the horizon.
    d = variant([&](const fs::path& p) {
        std::string s = index;
        const size_t a = s.find("\"lights\": [") + 11;
        const size_t e = s.find('}', a) + 1;
        const std::string first = s.substr(a, e - a);  // the zenith
        const size_t b = s.find("{", e);
        const size_t c = s.find('}', b) + 1;
        s.replace(b, c - b, first);
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("key 'lights'") && Catch::Contains("duplicates direction 0"));
    d = variant([&](const fs::path& p) {
        std::string s = index;
        const size_t a = s.find("\"views\": [");
        const size_t t = s.find("\"theta\": ", a) + 9;
        s.replace(t, s.find(',', t) - t, "1.9");
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("key 'views'") && Catch::Contains("below the horizon"));
    // Unknown key, broken JSON, wrong type.
    d = variant([&](const fs::path& p) {
        std::string s = index;
        replace(s, "\"version\": 1", "\"version\": 1, \"gamma\": 2.2");
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("unknown key 'gamma'"));
    d = variant([&](const fs::path& p) { spit(p / "btfz-images.json", index.substr(0, index.size() / 2)); });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("btfz-images.json") && Catch::Contains("JSON error"));
    d = variant([&](const fs::path& p) {
        std::string s = index;
        replace(s, "\"width\": 8", "\"width\": \"8\"");
        spit(p / "btfz-images.json", s);
    });
    CHECK_THROWS_WITH(open_source(d), Catch::Contains("key 'width'"));
    CHECK_THROWS_WITH(open_source(root.string()), Catch::Contains("not an image folder"));
}
