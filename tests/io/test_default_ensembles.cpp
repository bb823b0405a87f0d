// The default ensembles btfz ships (data/ensembles/index.txt, default_ensemble.hpp): every index line
// names a file that reads, whose shape and training pre-processing are the ones the line states, and
// every ring sampling the README says is covered finds its ensemble by shape.
#include <catch2/catch.hpp>

#include <fstream>
#include <set>
#include <sstream>

#include "btfz/format.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/io/synth_spec.hpp"

using namespace btfz;

namespace {
const std::string kIndexDir = std::string(BTFZ_SOURCE_DIR) + "/data/ensembles";
}

TEST_CASE("default ensembles: every index line matches its file", "[io][default]") {
    std::ifstream f(kIndexDir + "/index.txt");
    REQUIRE(f.good());
    std::string line;
    size_t entries = 0;
    std::set<std::string> files;
    while (std::getline(f, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream in(line);
        std::string file;
        Shape s;
        int log = -1, yuv = -1, norm = -1;
        REQUIRE((in >> file >> s.m1 >> s.m2 >> s.nL >> s.nV >> log >> yuv >> norm));
        INFO(line);
        CHECK(files.insert(file).second);  // one line per file
        const EnsembleSet e = read_ensemble(kIndexDir + "/" + file);
        REQUIRE(e.channels.size() == 3);
        for (const auto& c : e.channels) {
            CHECK(c.ensemble.shape == s);
            CHECK(c.ensemble.K == 8);
            CHECK(c.ensemble.joint_rank == 0);
        }
        const auto pre = io::ensemble_preprocess(e.training_json);
        REQUIRE(pre.has_value());
        CHECK(pre->log == (log != 0));
        CHECK(pre->yuv == (yuv != 0));
        CHECK(pre->normalize == (norm != 0));
        CHECK(!pre->ratio_chroma);
        ++entries;
    }
    CHECK(entries >= 4);
}

TEST_CASE("default ensembles: rings:2 to rings:5 at 10x10 patches have one, other shapes none", "[io][default]") {
    // The source tree's data/ is searched last; BTFZ_DATA_DIR (first) is not set by ctest.
    for (const char* name : {"rings:2", "rings:3", "rings:4", "rings:5"}) {
        INFO(name);
        const uint32_t n = uint32_t(io::named_directions(name).size());
        const auto d = io::find_default_ensemble(Shape{10, 10, n, n});
        REQUIRE(d.has_value());
        CHECK(d->path.find(std::string("rings") + name[6] + "_K8_linear.btfz") != std::string::npos);
        CHECK(!d->pre.log);
    }
    const uint32_t n6 = uint32_t(io::named_directions("rings:6").size());
    CHECK(!io::find_default_ensemble(Shape{10, 10, n6, n6}).has_value());
    const uint32_t n4 = uint32_t(io::named_directions("rings:4").size());
    CHECK(!io::find_default_ensemble(Shape{8, 8, n4, n4}).has_value());  // another patch size
}
