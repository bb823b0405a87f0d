// btfz bench train --json under mpirun (issue 12): points per second of every rank, the
// communication of one published-setting iteration and its sizes, the projection over N devices.
#include <catch2/catch.hpp>

#include <algorithm>

#include "mpi_fixture.hpp"

using namespace mpitest;

TEST_CASE("btfz bench train --json under mpirun -np 1 and 2 reports the MPI figures", "[mpi][bench]") {
    const std::string why = skip_reason();
    if (!why.empty()) {
        WARN(why << "; skipped");
        return;
    }
    mpi_env();
    Dir d("bench");
    for (int np : {1, 2}) {
        INFO("np " << np);
        const std::string out = d / ("b" + std::to_string(np) + ".json");
        const int rc = std::system((cmd(np, "bench train --shape 4x4x25x25 --tau 16 --points 2 --no-vulkan --json") +
                                    " >" + out + " 2>/dev/null").c_str());
        REQUIRE(WIFEXITED(rc));
        REQUIRE(WEXITSTATUS(rc) == 0);
        const std::string j = slurp(out);
        INFO(j);
        CHECK(j.find("\"ranks\": " + std::to_string(np)) != std::string::npos);
        CHECK(j.find("\"active\": true") != std::string::npos);
        // 2880 points in blocks of 4 batches of 16; Z = K (m1^2 + m2^2 + nL^2 + nV^2) = 8 x 1282.
        CHECK(j.find("\"published_blocks\": 45, \"points_per_block\": 64, \"z_doubles_per_channel\": 10256, "
                     "\"z_bytes_per_channel\": 82048") != std::string::npos);
        const size_t p = j.find("\"points_per_second_per_rank_soft\": [");
        REQUIRE(p != std::string::npos);
        const std::string list = j.substr(p, j.find(']', p) - p);
        CHECK(std::count(list.begin(), list.end(), ',') == np - 1);  // one figure per rank
        CHECK(j.find("\"devices\": 45") != std::string::npos);
        CHECK(j.find("\"comm_seconds_per_iteration\": ") != std::string::npos);
        CHECK(j.find("\"root_bytes_received_per_iteration\": " + std::string(np == 1 ? "0," : "1892624,")) !=
              std::string::npos);  // np 2: rank 1's 23 blocks of 82288 bytes
        CHECK(std::count(j.begin(), j.end(), '\n') == 1);  // one JSON line: rank 0 alone prints
    }
}
