// Orthonormality of a dictionary's columns for the validator's warning 7004 (spec 6.3, 6.9, 10):
// max |U^T U - I| over the entries checked, in double precision. Every diagonal entry is checked.
// The off-diagonal entries are all checked when that takes at most `max_products` multiply-adds
// (rows x atoms (atoms - 1) / 2); above it, as the spec allows, a fixed sample is: every adjacent
// pair (a, a + 1), and the pairs at upper-triangle indices floor(i P / q), i = 0 .. q - 1, where
// P = atoms (atoms - 1) / 2 and q = floor(max_products / rows). That bounds the check of a UBO2014
// joint mode (22,801 rows, r = 256: 7.4e8 products) to about 2^26 products per dictionary.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace btfz::detail {

constexpr uint64_t kOrthonormalMaxProducts = uint64_t(1) << 26;

inline double column_dot(const float* x, const float* y, uint64_t n) {
    double p0 = 0, p1 = 0, p2 = 0, p3 = 0;  // four partial sums: a joint mode has up to 22,801 rows
    const uint64_t n4 = n - n % 4;
    uint64_t r = 0;
    for (; r < n4; r += 4) {
        p0 += double(x[r]) * y[r];
        p1 += double(x[r + 1]) * y[r + 1];
        p2 += double(x[r + 2]) * y[r + 2];
        p3 += double(x[r + 3]) * y[r + 3];
    }
    for (; r < n; ++r) p0 += double(x[r]) * y[r];
    return (p0 + p1) + (p2 + p3);
}

// U is column-major, n rows by `atoms` columns.
inline double orthonormality_error(const float* U, uint64_t n, uint64_t atoms,
                                   uint64_t max_products = kOrthonormalMaxProducts) {
    double worst = 0;
    auto entry = [&](uint64_t a, uint64_t b) {
        const double s = column_dot(U + a * n, U + b * n, n);
        worst = std::max(worst, std::fabs(s - (a == b ? 1.0 : 0.0)));
    };
    for (uint64_t a = 0; a < atoms; ++a) entry(a, a);
    const uint64_t P = atoms * (atoms - (atoms > 0)) / 2;
    if (n == 0 || P == 0) return worst;
    if (n * P <= max_products) {
        for (uint64_t a = 0; a < atoms; ++a)
            for (uint64_t b = a + 1; b < atoms; ++b) entry(a, b);
        return worst;
    }
    for (uint64_t a = 0; a + 1 < atoms; ++a) entry(a, a + 1);
    // Upper-triangle index t of (a, b), a < b, row by row: start(a) + (b - a - 1), where
    // start(a) = a (2 atoms - a - 1) / 2 pairs come before row a.
    auto start = [&](uint64_t a) { return a * (2 * atoms - a - 1) / 2; };
    const uint64_t q = std::max<uint64_t>(1, max_products / n);
    for (uint64_t i = 0; i < q; ++i) {
        const uint64_t t = uint64_t((unsigned __int128)i * P / q);
        uint64_t lo = 0, hi = atoms - 1;  // the last a with start(a) <= t
        while (lo + 1 < hi) {
            const uint64_t mid = (lo + hi) / 2;
            (start(mid) <= t ? lo : hi) = mid;
        }
        const uint64_t a = start(hi) <= t ? hi : lo;
        entry(a, a + 1 + (t - start(a)));
    }
    return worst;
}

}  // namespace btfz::detail
