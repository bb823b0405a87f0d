// External check against the published SparseBTF release (../shared/data/sparsebtf): decoding
// reproduces the published representation, and re-encoding reconstructed carpet07 U patches
// with the published dictionaries recovers the published membership and locations.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>

#include "btfz/engine/decoder.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/half.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "engine_fixture.hpp"

using namespace btfz;

namespace {

const std::string kData = std::string(BTFZ_SHARED_DIR) + "/data/sparsebtf";

bool have_data() {
    std::ifstream f(kData + "/dictionaries/DictEnsOrth4DU.bin");
    return bool(f);
}

// Direct evaluation of the reconstruction (spec section 8.1) from the release arrays, independent of our model:
// X[i1,i2,l,v] = sum s * U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4], U(j,k)[r,a] = bin[off_j + k n n + a n + r].
double direct_texel(const std::vector<uint16_t>& dict_bin, const io::ReleaseCoefficients& c,
                    const std::vector<uint64_t>& first, uint32_t patch, uint32_t i1, uint32_t i2, uint32_t l,
                    uint32_t v) {
    const uint64_t n[4] = {10, 10, 151, 151}, K = 8;
    uint64_t off[4] = {0, 0, 0, 0};
    for (int j = 1; j < 4; ++j) off[j] = off[j - 1] + K * n[j - 1] * n[j - 1];
    const uint64_t k = c.membership[patch];
    auto U = [&](int j, uint64_t r, uint64_t a) { return double(half_to_float(dict_bin[off[j] + k * n[j] * n[j] + a * n[j] + r])); };
    double sum = 0;
    for (uint64_t q = first[patch]; q < first[patch] + c.counts[patch]; ++q) {
        uint64_t loc = c.locations[q];
        const uint64_t l1 = loc % 10, l2 = (loc / 10) % 10, l3 = (loc / 100) % 151, l4 = loc / 15100;
        sum += double(half_to_float(c.values[q])) * U(0, i1, l1) * U(1, i2, l2) * U(2, l, l3) * U(3, v, l4);
    }
    return sum;
}

std::vector<uint16_t> read_halves(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::vector<char> b((std::istreambuf_iterator<char>(f)), {});
    std::vector<uint16_t> h(b.size() / 2);
    std::memcpy(h.data(), b.data(), h.size() * 2);
    return h;
}

}  // namespace

TEST_CASE("published carpet07 U: GPU decode reproduces the published representation") {
    if (!have_data()) {
        WARN("skipped: " << kData << " not present");
        return;
    }
    const Ensemble dict = io::read_release_dictionaries(kData + "/dictionaries/DictEnsOrth4DU.bin");
    const auto coef = io::read_release_coefficients(kData + "/carpet07/Coeffs_BTF_carpet07_1e-05_U.bin");
    const auto bin = read_halves(kData + "/dictionaries/DictEnsOrth4DU.bin");
    std::vector<uint64_t> first(coef.counts.size() + 1, 0);
    for (size_t p = 0; p < coef.counts.size(); ++p) first[p + 1] = first[p] + coef.counts[p];

    Material m;
    m.width = m.height = 400;
    m.m1 = m.m2 = 10;
    m.K = 8;
    m.lights.resize(151);
    m.views.resize(151);
    m.pre.normalize = false;
    SparseChannel u;
    u.name = 'U';
    u.tau = 64;
    u.ensemble = dict;
    u.membership = coef.membership;
    u.counts = coef.counts;
    u.locations = coef.locations;
    u.values = coef.values;
    m.channels.push_back(u);
    engine::GpuDecoder dec(test::context(), m);
    engine::Rng rng(2023);
    const auto q = test::random_queries(rng, 64, 400, 400, 151, 151, false);
    const auto v = dec.values(q);
    for (size_t i = 0; i < q.size(); ++i) {
        const uint32_t patch = q[i].x / 10 + 40 * (q[i].y / 10);
        const double ref = direct_texel(bin, coef, first, patch, q[i].x % 10, q[i].y % 10, q[i].light, q[i].view);
        CHECK(v[3 * i + 1] == Approx(ref).epsilon(1e-4).margin(1e-5));
    }
}

TEST_CASE("published carpet07 U: re-encoding reconstructed patches recovers membership and locations") {
    if (!have_data()) {
        WARN("skipped: " << kData << " not present");
        return;
    }
    const Ensemble dict = io::read_release_dictionaries(kData + "/dictionaries/DictEnsOrth4DU.bin");
    const auto coef = io::read_release_coefficients(kData + "/carpet07/Coeffs_BTF_carpet07_1e-05_U.bin");
    std::vector<uint64_t> first(coef.counts.size() + 1, 0);
    for (size_t p = 0; p < coef.counts.size(); ++p) first[p + 1] = first[p] + coef.counts[p];
    INFO("max |U^T U - I| of the published fp16 dictionaries: " << engine::orthonormality_error(dict));

    const uint32_t patches[] = {0, 431, 1201, 1599};
    const uint32_t P = 4;
    const uint64_t N = dict.shape.size();
    std::vector<float> S(P * N, 0.f), X(P * N);
    std::vector<uint8_t> member(P);
    for (uint32_t i = 0; i < P; ++i) {
        const uint32_t p = patches[i];
        member[i] = coef.membership[p];
        for (uint64_t q = first[p]; q < first[p + 1]; ++q) S[i * N + coef.locations[q]] = half_to_float(coef.values[q]);
    }
    auto gpu = engine::make_vulkan_kernels(test::context());
    gpu->set_ensemble(dict);
    gpu->reconstruct(S.data(), member.data(), P, X.data());

    engine::EncodeParams prm;
    prm.tau = 64;
    prm.epsilon = 1e-5f;
    prm.early_stop = false;
    prm.error_model = ErrorModel::Gram;
    std::vector<engine::PointCode> out(P);
    gpu->encode(X.data(), P, prm, out.data());
    uint64_t found = 0, total = 0;
    for (uint32_t i = 0; i < P; ++i) {
        const uint32_t p = patches[i];
        CHECK(out[i].membership == coef.membership[p]);
        std::set<uint32_t> pub(coef.locations.begin() + first[p], coef.locations.begin() + first[p + 1]);
        for (uint32_t l : out[i].locations) found += pub.count(l);
        total += pub.size();
        // The Gram model keeps the error honest on non-orthonormal fp16 dictionaries: it stays >= 0,
        // where the energy shortcut goes negative (measured in tests/io/test_sparsebtf_release.cpp).
        // Float rounding of the device's per-coefficient terms stays far below epsilon.
        for (double e : out[i].dict_error) CHECK(e >= -0.01 * prm.epsilon);
    }
    INFO("locations recovered " << found << " of " << total);
    CHECK(double(found) >= 0.99 * double(total));

    // The energy shortcut on the same patches: negative errors (why the Gram model exists).
    prm.error_model = ErrorModel::Energy;
    gpu->encode(X.data(), 1, prm, out.data());
    INFO("energy-model error per element " << out[0].dict_error[out[0].membership]);
    CHECK(out[0].dict_error[out[0].membership] < -0.5 * prm.epsilon);
}
