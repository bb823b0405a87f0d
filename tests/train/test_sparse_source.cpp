// Training on channel data without RGB: patches rebuilt from stored coefficients
// (engine::SparseChannelTrainingSet) equal the direct formula
//   X[i1,i2,l,v] = sum over kept s of s U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4]
// on the published carpet07 U data, and `btfz train` accepts an imported U/V-only .btfz.
// Skips (WARN) when the shared data are absent.
#include <catch2/catch.hpp>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "train/train_fixture.hpp"

using namespace btfz;

namespace {

const std::string kData = std::string(BTFZ_SHARED_DIR) + "/data/sparsebtf";

bool exists(const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
}

}  // namespace

TEST_CASE("patches rebuilt from published coefficients equal the direct formula", "[train][sparse]") {
    const std::string dict = kData + "/dictionaries/DictEnsOrth4DU.bin";
    const std::string coef = kData + "/carpet07/Coeffs_BTF_carpet07_1e-05_U.bin";
    if (!exists(dict) || !exists(coef)) {
        WARN("skipped: published data not present under " << kData);
        return;
    }
    SparseChannel c;
    c.name = 'U';
    c.ensemble = io::read_release_dictionaries(dict, 8);
    auto rc = io::read_release_coefficients(coef, 8, 1600);
    c.membership = rc.membership;
    c.counts = rc.counts;
    c.locations = rc.locations;
    c.values = rc.values;
    const Shape s = c.ensemble.shape;
    const std::vector<uint32_t> patches = {5, 1234};
    engine::SparseChannelTrainingSet set(c, s, engine::make_vulkan_kernels(test::context()), patches);
    REQUIRE(set.count() == 2);
    const uint64_t N = s.size();
    std::vector<float> X(2 * N);
    set.read(0, 2, X.data());

    std::vector<uint64_t> offset(1601, 0);
    for (uint32_t p = 0; p < 1600; ++p) offset[p + 1] = offset[p] + c.counts[p];
    engine::Rng rng(17);
    for (uint32_t i = 0; i < 2; ++i) {
        const uint32_t p = patches[i], k = c.membership[p];
        double scale = 0;  // sum |s|: bounds every element's size
        for (uint64_t q = offset[p]; q < offset[p + 1]; ++q) scale += std::fabs(half_to_float(c.values[q]));
        double worst = 0;
        for (int t = 0; t < 64; ++t) {
            // Half the elements at random, half at a coefficient's own (l3, l4) where the value is large.
            uint32_t i1 = uint32_t(rng.next() % s.m1), i2 = uint32_t(rng.next() % s.m2);
            uint32_t l = uint32_t(rng.next() % s.nL), v = uint32_t(rng.next() % s.nV);
            if (t % 2) {
                const uint32_t loc = c.locations[offset[p] + rng.next() % c.counts[p]];
                l = uint32_t(loc / (s.m1 * s.m2)) % s.nL;
                v = uint32_t(loc / (uint64_t(s.m1) * s.m2 * s.nL));
            }
            double want = 0;
            for (uint64_t q = offset[p]; q < offset[p + 1]; ++q) {
                uint32_t r = c.locations[q];
                const uint32_t l1 = r % s.m1, l2 = (r / s.m1) % s.m2, l3 = (r / (s.m1 * s.m2)) % s.nL,
                               l4 = uint32_t(r / (uint64_t(s.m1) * s.m2 * s.nL));
                want += double(half_to_float(c.values[q])) * c.ensemble.at(0, k, i1, l1) * c.ensemble.at(1, k, i2, l2) *
                        c.ensemble.at(2, k, l, l3) * c.ensemble.at(3, k, v, l4);
            }
            const double got = X[i * N + s.index(i1, i2, l, v)];
            worst = std::max(worst, std::fabs(got - want));
        }
        INFO("patch " << p << ": worst |rebuilt - formula| " << worst << ", sum |s| " << scale);
        CHECK(worst <= 1e-5 * scale);
        double energy = 0, coeffs = 0;  // Parseval (dictionaries orthonormal to fp16 accuracy)
        for (uint64_t j = 0; j < N; ++j) energy += double(X[i * N + j]) * X[i * N + j];
        for (uint64_t q = offset[p]; q < offset[p + 1]; ++q) coeffs += std::pow(half_to_float(c.values[q]), 2);
        CHECK(std::fabs(energy - coeffs) <= 1e-2 * coeffs);
    }
}

TEST_CASE("btfz train trains on a U/V-only .btfz from its coefficients", "[train][sparse][cli]") {
    const std::string bin = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";
    if (!exists(kData + "/carpet07/Coeffs_BTF_carpet07_1e-05_U.bin") || !exists(bin)) {
        WARN("skipped: published data or the btfz binary not present");
        return;
    }
    const std::string dir = std::string(BTFZ_BINARY_DIR) + "/test_train_sparse_" + std::to_string(getpid());
    ::mkdir(dir.c_str(), 0755);
    const std::string mat = dir + "/carpet07.btfz", out = dir + "/e.btfz";
    auto run = [&](const std::string& args) {
        const int r = std::system((bin + " " + args + " >/dev/null 2>&1").c_str());
        return WIFEXITED(r) ? WEXITSTATUS(r) : -1;
    };
    REQUIRE(run("import-sparsebtf --dictionaries " + kData + "/dictionaries --coefficients " + kData +
                "/carpet07 --material carpet07 --angles " + kData + "/bonn_angles.bin --out " + mat) == 0);
    // Y is not in the file: refused before any work, no output.
    CHECK(run("train --input " + mat + " --channels Y --tau 64 --out " + out) == 3);
    CHECK_FALSE(exists(out));
    // Default channels: those the file holds (U, V); one patch, K = 1, one iteration.
    REQUIRE(run("train --input " + mat + " --tau 64 --dicts 1 --max-points 1 --max-iterations 1 --max-rounds 1 --out " +
                out) == 0);
    auto set = read_ensemble(out);
    REQUIRE(set.channels.size() == 2);
    CHECK(set.channels[0].name == 'U');
    CHECK(set.channels[1].name == 'V');
    CHECK(set.channels[0].ensemble.shape == (Shape{10, 10, 151, 151}));
    std::system(("rm -rf " + dir).c_str());
}
