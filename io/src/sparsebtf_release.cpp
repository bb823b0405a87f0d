// Readers for the SparseBTF reference release files. The release stores no
// headers beyond the coefficient dims, so every size is cross-checked before anything is trusted.
#include "btfz/io/sparsebtf_release.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "binary_reader.hpp"
#include "btfz/half.hpp"

namespace btfz::io {
namespace {
[[noreturn]] void bad(const std::string& path, const std::string& what) {
    throw std::runtime_error(path + ": " + what);
}
}  // namespace

Ensemble read_release_dictionaries(const std::string& path, uint32_t K) {
    if (K == 0) bad(path, "dictionary count K must be > 0");
    const std::vector<uint8_t> data = detail::read_whole_file(path);
    if (data.size() % 2) bad(path, "size " + std::to_string(data.size()) + " is not a whole number of fp16 values");
    const uint64_t elements = data.size() / 2;
    // K * (2 * 10^2 + 2 * n^2) = elements, solved for n.
    const uint32_t m = 10;
    if (elements % K) bad(path, std::to_string(elements) + " fp16 values are not divisible by K = " + std::to_string(K));
    const uint64_t per_k = elements / K;
    if (per_k <= 2ull * m * m || (per_k - 2ull * m * m) % 2)
        bad(path, "size does not match K x (2 x 10^2 + 2 x n^2) fp16 values");
    const uint64_t n2 = (per_k - 2ull * m * m) / 2;
    uint64_t n = uint64_t(std::llround(std::sqrt(double(n2))));
    if (n * n != n2) bad(path, "size does not match K x (2 x 10^2 + 2 x n^2) fp16 values for any integer n");

    Ensemble e;
    e.K = K;
    e.shape = Shape{m, m, uint32_t(n), uint32_t(n)};
    detail::ByteCursor cur(data.data(), data.size(), path);
    for (int j = 0; j < 4; ++j) {
        const uint64_t count = uint64_t(e.shape.dim(j)) * e.shape.dim(j) * K;
        e.mode[j].resize(count);
        for (uint64_t i = 0; i < count; ++i) e.mode[j][i] = half_to_float(cur.get<uint16_t>("dictionary value"));
    }
    for (int j = 0; j < 4; ++j)
        for (float v : e.mode[j])
            if (!std::isfinite(v)) bad(path, "mode " + std::to_string(j + 1) + " holds a non-finite value");
    return e;
}

ReleaseCoefficients read_release_coefficients(const std::string& path, uint32_t K, uint32_t patches) {
    const std::vector<uint8_t> data = detail::read_whole_file(path);
    detail::ByteCursor cur(data.data(), data.size(), path);
    uint16_t dims[4];
    for (auto& d : dims) d = cur.get<uint16_t>("dims");
    ReleaseCoefficients rc;
    rc.shape = Shape{dims[0], dims[1], dims[2], dims[3]};
    if (!dims[0] || !dims[1] || !dims[2] || !dims[3]) bad(path, "a dimension is zero");
    if (rc.shape.size() >= (1ull << 24)) bad(path, "dims product " + std::to_string(rc.shape.size()) + " does not fit 24-bit locations");
    // size = 8 + 8 N (LNZ) + 2 P (M) + 2 P (NNZ) + 2 N (values)
    const uint64_t fixed = 8 + 4ull * patches;
    if (data.size() < fixed || (data.size() - fixed) % 10)
        bad(path, "size " + std::to_string(data.size()) + " is not 8 + 4 x " + std::to_string(patches) +
                      " patches + 10 bytes per coefficient");
    const uint64_t N = (data.size() - fixed) / 10;

    rc.locations.resize(N);
    for (uint64_t i = 0; i < N; ++i) {
        uint16_t l[4];
        for (int j = 0; j < 4; ++j) {
            l[j] = cur.get<uint16_t>("location");
            if (l[j] >= dims[j])
                cur.fail("coefficient " + std::to_string(i) + ": index l" + std::to_string(j + 1) + " = " +
                         std::to_string(l[j]) + " >= " + std::to_string(dims[j]));
        }
        rc.locations[i] = uint32_t(rc.shape.index(l[0], l[1], l[2], l[3]));
    }
    rc.membership.resize(patches);
    for (uint32_t p = 0; p < patches; ++p) {
        const uint16_t m = cur.get<uint16_t>("membership");
        if (m >= K) cur.fail("patch " + std::to_string(p) + ": membership " + std::to_string(m) + " >= K = " + std::to_string(K));
        rc.membership[p] = uint8_t(m);
    }
    rc.counts.resize(patches);
    uint64_t total = 0;
    for (uint32_t p = 0; p < patches; ++p) total += rc.counts[p] = cur.get<uint16_t>("count");
    if (total != N)
        bad(path, "counts sum to " + std::to_string(total) + " but the file holds " + std::to_string(N) + " coefficients");
    rc.values.resize(N);
    for (uint64_t i = 0; i < N; ++i) rc.values[i] = cur.get<uint16_t>("value");
    return rc;
}

Preprocess read_release_mean_std(const std::string& path, uint32_t nL, uint32_t nV) {
    const std::vector<uint8_t> data = detail::read_whole_file(path);
    const uint64_t n = uint64_t(nL) * nV;
    if (data.size() != 2 * n * 8)
        bad(path, "size " + std::to_string(data.size()) + " is not 2 x " + std::to_string(n) + " float64 (nL x nV = " +
                      std::to_string(nL) + " x " + std::to_string(nV) + ")");
    detail::ByteCursor cur(data.data(), data.size(), path);
    Preprocess pre;
    pre.log = pre.yuv = pre.normalize = true;
    pre.log_epsilon = 1e-5f;
    pre.mean.resize(n);
    pre.stddev.resize(n);
    for (uint64_t j = 0; j < n; ++j) {
        const double m = cur.get<double>("mean");
        if (!std::isfinite(m)) cur.fail("mean " + std::to_string(j) + " is not finite");
        pre.mean[j] = float(m);
    }
    for (uint64_t j = 0; j < n; ++j) {
        const double s = cur.get<double>("stddev");
        if (!(s > 0) || !std::isfinite(s)) cur.fail("standard deviation " + std::to_string(j) + " is not positive and finite");
        pre.stddev[j] = float(s);
    }
    return pre;
}

std::vector<Direction> read_release_angles(const std::string& path) {
    const std::vector<uint8_t> data = detail::read_whole_file(path);
    if (data.empty() || data.size() % 24) bad(path, "size " + std::to_string(data.size()) + " is not 3 rows of float64");
    const uint64_t n = data.size() / 24;
    std::vector<double> rows(3 * n);
    std::memcpy(rows.data(), data.data(), data.size());
    std::vector<Direction> dirs(n);
    const double half_pi = 1.5707963267948966;
    for (uint64_t i = 0; i < n; ++i) {
        const double phi = rows[i], elevation = rows[n + i], index = rows[2 * n + i];
        if (index != double(i + 1)) bad(path, "row 3 entry " + std::to_string(i) + " is " + std::to_string(index) + ", expected " + std::to_string(i + 1));
        if (!std::isfinite(phi) || !(elevation >= 0 && elevation <= half_pi + 1e-9))
            bad(path, "direction " + std::to_string(i + 1) + " is below the horizon or not finite");
        dirs[i].theta = float(half_pi - elevation);
        dirs[i].phi = float(phi);
    }
    return dirs;
}

}  // namespace btfz::io
