// btfz compress-many (issue 12): a list of three tiny synthetic materials with one ensemble, on one
// process and under mpirun -np 1 and 2 (rank 0 hands out the materials): the same files and the
// same summary figures; a second run skips the outputs that validate and redoes a missing and a
// damaged one; a bad list is a clear error.
#include <catch2/catch.hpp>

#include <fstream>
#include <vector>

#include "mpi_fixture.hpp"

using namespace mpitest;

namespace {

std::vector<std::vector<std::string>> csv(const std::string& path) {
    std::vector<std::vector<std::string>> rows;
    std::ifstream f(path);
    std::string line;
    while (std::getline(f, line)) {
        std::vector<std::string> v;
        std::string cur;
        bool q = false;
        for (char c : line) {
            if (c == '"') q = !q;
            else if (c == ',' && !q) v.push_back(cur), cur.clear();
            else cur += c;
        }
        v.push_back(cur);
        rows.push_back(v);
    }
    return rows;
}

const char* kNames[3] = {"synth_leather_size=16_sampling=small.btfz", "synth_leather_size=16_sampling=small_seed=2.btfz",
                         "synth_fabric_size=12_sampling=small.btfz"};

}  // namespace

TEST_CASE("btfz compress-many on one process and under mpirun -np 1 and 2 then a resume skips valid outputs",
          "[mpi][compress-many]") {
    const std::string why = skip_reason();
    if (!why.empty()) {
        WARN(why << "; skipped");
        return;
    }
    mpi_env();
    Dir d("many");
    {
        std::ofstream l(d / "list.txt");
        l << "# three tiny materials\nsynth:leather,size=16,sampling=small\n\n  synth:leather,size=16,sampling=small,seed=2\n"
             "synth:fabric,size=12,sampling=small\n";
    }
    REQUIRE(sh(cmd(0, "train --input synth:leather,size=16,sampling=small --patch 4x4 --tau 8 --dicts 2 "
                      "--max-iterations 2 --max-rounds 1 --quiet --out " + (d / "e.btfz"))) == 0);
    const std::string args = "compress-many --list " + (d / "list.txt") + " --ensemble " + (d / "e.btfz") +
                             " --patch 4x4 --tau 16,8,8 --out-dir ";
    REQUIRE(sh(cmd(0, args + (d / "p")), d / "p.log") == 0);
    const auto ref = csv(d / "p/summary.csv");
    REQUIRE(ref.size() == 4);
    CHECK(ref[0][0] == "material");
    CHECK(ref[0][4] == "snr_db");
    CHECK(ref[0][9] == "psnr_db");
    CHECK(ref[1][0] == "synth:leather,size=16,sampling=small");
    CHECK(ref[2][0] == "synth:leather,size=16,sampling=small,seed=2");
    for (int i = 0; i < 3; ++i) {
        CHECK(ref[1 + i][1] == kNames[i]);
        CHECK(ref[1 + i][2] == "ok");
        CHECK(std::stoull(ref[1 + i][3]) == slurp(d / ("p/" + std::string(kNames[i]))).size());
        const double snr = std::stod(ref[1 + i][4]);
        CHECK(snr > 5);  // tau 16 of 10000 values: a coarse but real approximation
        CHECK(snr < 40);
        const double psnr = std::stod(ref[1 + i][9]);  // btfz compare's linear-RGB PSNR
        CHECK(psnr > 5);
        CHECK(psnr < 60);
    }
    const std::string pj = slurp(d / "p/summary.json");
    CHECK(pj.find("\"compressed\": 3, \"skipped\": 0, \"failed\": 0, \"pending\": 0") != std::string::npos);

    for (int np : {1, 2}) {
        INFO("np " << np);
        const std::string out = d / ("n" + std::to_string(np));
        REQUIRE(sh(cmd(np, args + out), out + ".log") == 0);
        const auto rows = csv(out + "/summary.csv");
        REQUIRE(rows.size() == ref.size());
        for (size_t r = 0; r < rows.size(); ++r)
            for (int c = 0; c < 8; ++c) CHECK(rows[r][size_t(c)] == ref[r][size_t(c)]);  // all but seconds
        for (const char* n : kNames) CHECK(slurp(out + "/" + n) == slurp(d / ("p/" + std::string(n))));
        if (np == 2) CHECK(slurp(out + ".log").find("[rank 1]") != std::string::npos);
    }

    // Resume under mpirun -np 2: the first output is kept, the second is missing, the third damaged.
    const std::string out = d / "n2";
    std::remove((out + "/" + kNames[1]).c_str());
    {
        std::string bytes = slurp(out + "/" + kNames[2]);
        bytes.resize(bytes.size() / 2);
        std::ofstream(out + "/" + kNames[2], std::ios::binary | std::ios::trunc) << bytes;
    }
    REQUIRE(sh(cmd(2, args + out), out + ".resume.log") == 0);
    const auto rows = csv(out + "/summary.csv");
    REQUIRE(rows.size() == 4);
    CHECK(rows[1][2] == "skipped");
    CHECK(rows[1][4] == ref[1][4]);  // the figures of the previous summary
    CHECK(rows[2][2] == "ok");
    CHECK(rows[3][2] == "ok");
    for (const char* n : kNames) CHECK(slurp(out + "/" + n) == slurp(d / ("p/" + std::string(n))));
    CHECK(slurp(out + ".resume.log").find("1 to compress") == std::string::npos);
    CHECK(slurp(out + ".resume.log").find("2 to compress, 1 skipped") != std::string::npos);
    CHECK(slurp(out + "/summary.json").find("\"compressed\": 2, \"skipped\": 1") != std::string::npos);

    // A missing list, an empty list, a source that cannot be read (recorded as failed, exit 4).
    CHECK(sh(cmd(0, "compress-many --list " + (d / "none.txt") + " --out-dir " + (d / "x")), d / "x.log") == 2);
    CHECK(slurp(d / "x.log").find("none.txt") != std::string::npos);
    std::ofstream(d / "empty.txt") << "# nothing\n\n";
    CHECK(sh(cmd(0, "compress-many --list " + (d / "empty.txt") + " --out-dir " + (d / "x")), d / "x.log") == 3);
    std::ofstream(d / "bad.txt") << (d / "missing.btf") << "\nsynth:fabric,size=12,sampling=small\n";
    CHECK(sh(cmd(2, "compress-many --list " + (d / "bad.txt") + " --patch 4x4 --tau 8 --out-dir " + (d / "b")),
             d / "b.log") == 4);
    const auto bad = csv(d / "b/summary.csv");
    REQUIRE(bad.size() == 3);
    CHECK(bad[1][2] == "failed");
    CHECK(bad[1][10].find("missing.btf") != std::string::npos);
    CHECK(bad[2][2] == "ok");
}
