// The PCA baseline: allocation by hand, Eckart-Young (the truncation error is the sum of the
// discarded eigenvalues) through both Gram matrices, error falling with bytes, memory refusal.
#include <catch2/catch.hpp>

#include <cmath>

#include "btfz/engine/compare.hpp"
#include "btfz/engine/pca.hpp"
#include "btfz/io/source.hpp"
#include "quality/quality_fixture.hpp"

using namespace btfz;
using namespace btfz::engine;

namespace {
// Squared error of a model in its own transform space over every pair, computed here.
double own_error(const PairImages& img, const PcaModel& m) {
    const uint64_t T = img.texels();
    std::vector<float> s(3 * T), c(3 * T);
    double e = 0;
    for (uint32_t j = 0; j < img.pairs(); ++j) {
        img.image(j, s.data());
        m.channels(j, c.data());
        for (uint64_t t = 0; t < T; ++t) {
            const float rgb[3] = {s[t], s[T + t], s[2 * T + t]};
            float v[3];
            pca_forward(m.transform, rgb, v);
            for (int k = 0; k < 3; ++k) e += std::pow(double(c[k * T + t]) - v[k], 2);
        }
    }
    return e;
}
}  // namespace

TEST_CASE("pca: greedy allocation per byte by hand") {
    PcaAnalysis a;
    a.texels = 1;
    a.pairs = 1;  // 4 bytes per component
    a.ch[0].eigenvalues = {10, 5, 1};
    a.ch[1].eigenvalues = {7, 0.5};
    a.ch[2].eigenvalues = {12, 8};
    for (int c = 0; c < 3; ++c) a.ch[c].rank = uint32_t(a.ch[c].eigenvalues.size());
    // 4 components: 12 (V), 10 (Y), 8 (V), 7 (U).
    CHECK(pca_allocate(a, 16, PcaAllocation::Eigenvalue) == std::array<uint32_t, 3>{1, 1, 2});
    CHECK(pca_allocate(a, 19, PcaAllocation::Eigenvalue) == std::array<uint32_t, 3>{1, 1, 2});
    // 3 components: 12, 10, 8.
    CHECK(pca_allocate(a, 15, PcaAllocation::Eigenvalue) == std::array<uint32_t, 3>{1, 0, 2});
    // Weights 1, 3, 0.5: gains Y 10, 5, 1; U 21, 1.5; V 6, 4 -> U, Y, V, Y, V.
    a.ch[1].rgb_weight = 3;
    a.ch[2].rgb_weight = 0.5;
    CHECK(pca_allocate(a, 20, PcaAllocation::Weighted) == std::array<uint32_t, 3>{2, 1, 2});
    CHECK(pca_allocate(a, 12, PcaAllocation::Weighted) == std::array<uint32_t, 3>{1, 1, 1});
    CHECK(pca_allocate(a, 16, PcaAllocation::Equal) == std::array<uint32_t, 3>{2, 1, 1});
    // More than every channel holds: all of it.
    CHECK(pca_allocate(a, 400, PcaAllocation::Eigenvalue) == std::array<uint32_t, 3>{3, 2, 2});
    CHECK(a.ch[0].discarded(1) == 6.0);
}

TEST_CASE("pca: truncation error equals the discarded eigenvalues, both Gram matrices") {
    // 20 x 20 texels, 25 x 25 pairs: texels x texels Gram; 30 x 30: pairs x pairs.
    for (const char* spec : {"synth:leather,size=20,sampling=small", "synth:brushed_metal,size=30,sampling=small"}) {
        auto src = io::open_source(spec);
        PairImages img(*src, uint64_t(1) << 28);
        const auto an = pca_analyse(img,
                                    {PcaTransform::LinearRgb, PcaTransform::LogYRatioUV, PcaTransform::YuvOfLogRgb},
                                    12, INFINITY);
        REQUIRE(an.size() == 3);
        CHECK(an[0].gram_over_pairs == (img.pairs() <= img.texels()));
        for (const PcaAnalysis& a : an) {
            INFO(spec << " " << pca_transform_name(a.transform));
            for (int c = 0; c < 3; ++c) {
                double sum = 0;
                for (double e : a.ch[c].eigenvalues) sum += e;
                CHECK(sum == Approx(a.ch[c].energy).epsilon(1e-9));  // trace of the Gram = ||A||^2
                CHECK(a.ch[c].rank == 12);
            }
            double last = INFINITY;
            for (uint32_t k : {1u, 3u, 6u, 12u}) {
                const std::array<uint32_t, 3> ranks{k, k, k};
                const double discarded = a.ch[0].discarded(k) + a.ch[1].discarded(k) + a.ch[2].discarded(k);
                const double exact = own_error(img, pca_model(a, ranks, false));
                INFO("rank " << k << ": discarded " << discarded << ", measured " << exact);
                CHECK(exact == Approx(discarded).epsilon(2e-4));
                CHECK(exact < last);
                last = exact;
                // fp16 factors only add their rounding.
                const double rounded = own_error(img, pca_model(a, ranks, true));
                CHECK(rounded >= exact * (1 - 1e-6));
                CHECK(rounded < exact * 1.05 + 1e-6 * a.ch[0].energy);
            }
        }
    }
}

TEST_CASE("pca: the baseline of compare gains with bytes and stays within them") {
    auto src = io::open_source("synth:stone,size=20,sampling=small");
    std::vector<std::vector<float>> rgb(625, std::vector<float>(3 * 400));
    for (uint32_t j = 0; j < 625; ++j) src->read_image(j % 25, j / 25, rgb[j].data());
    const Material m = btfz_quality::identity_material(20, 20, 2, 2, src->lights(), src->views(), rgb);
    CompareParams p;
    p.baseline = true;
    p.pairs = 50;
    const uint64_t comp = 2 * (400 + 625);
    // The file's bytes hold 6 components; the sweep asks for 2, 18 and 6 from the same analysis.
    p.bytes = 6 * comp + comp / 2;
    p.baseline_sweep = {2 * comp + comp / 2, 18 * comp + comp / 2, 6 * comp + comp / 2};
    const CompareResult r = compare(*src, m, p);
    REQUIRE(r.has_baseline);
    REQUIRE(r.sweep.size() == 3);
    CHECK(r.baseline.bytes == 6 * comp);
    CHECK(r.baseline_model.ranks[0] + r.baseline_model.ranks[1] + r.baseline_model.ranks[2] == 6);
    for (const PcaCandidate& c : r.candidates) {
        CHECK(c.bytes <= p.bytes);
        CHECK(c.psnr_rgb <= r.baseline.psnr_rgb);
    }
    CHECK(r.candidates.size() >= 3);
    for (int i = 0; i < 3; ++i) {
        const uint64_t k = i == 0 ? 2 : i == 1 ? 18 : 6;
        CHECK(r.sweep[i].figures.bytes == k * comp);
        CHECK(r.sweep[i].model.ranks[0] + r.sweep[i].model.ranks[1] + r.sweep[i].model.ranks[2] == k);
    }
    CHECK(r.sweep[0].figures.psnr_rgb < r.baseline.psnr_rgb);
    CHECK(r.baseline.psnr_rgb < r.sweep[1].figures.psnr_rgb);
    CHECK(r.sweep[2].figures.psnr_rgb == r.baseline.psnr_rgb);  // the same budget, the same model
    CHECK(r.sweep[1].figures.psnr_rgb > 25);
    // A sweep point equals a compare at that budget alone (fewer components analysed, same leading ones).
    p.bytes = 2 * comp + comp / 2;
    p.baseline_sweep.clear();
    const CompareResult alone = compare(*src, m, p);
    CHECK(alone.baseline.psnr_rgb == Approx(r.sweep[0].figures.psnr_rgb).epsilon(1e-9));
}

TEST_CASE("pca: a Gram matrix above the memory limit is refused with its size") {
    auto src = io::open_source("synth:leather,size=20,sampling=small");
    PairImages img(*src, 0);
    PcaLimits lim;
    lim.memory_limit_bytes = 2 * 8 * 400 * 400 - 1;  // one 400 x 400 Gram and the solver's copy, less a byte
    CHECK_THROWS_WITH(pca_analyse(img, {PcaTransform::LinearRgb}, 4, INFINITY, lim),
                      Catch::Contains("400 x 400 doubles") && Catch::Contains("memory limit"));
    lim.memory_limit_bytes += 1;
    PcaTiming tm;
    const auto a = pca_analyse(img, {PcaTransform::LinearRgb}, 4, INFINITY, lim, &tm);
    CHECK(a[0].ch[2].rank == 4);
    CHECK(tm.source_passes == 4);  // one Gram per pass (3), then the factors
    // Factors: 3 channels x 400 components x 4 (400 + 625) bytes = 4.9 MB, above 2.6 MB.
    CHECK_THROWS_WITH(pca_analyse(img, {PcaTransform::LinearRgb}, 1000, INFINITY, lim),
                      Catch::Contains("factors of 400 components") && Catch::Contains("memory limit"));
}

TEST_CASE("pca: eigen-decompositions on several threads give the same analysis") {
    auto src = io::open_source("synth:fabric,size=20,sampling=small");
    PairImages img(*src, uint64_t(1) << 28);
    PcaLimits one, two;
    one.threads = 1;
    two.threads = 2;
    const std::vector<PcaTransform> t{PcaTransform::LinearRgb, PcaTransform::YuvOfLogRgb};
    const auto a = pca_analyse(img, t, 5, INFINITY, one), b = pca_analyse(img, t, 5, INFINITY, two);
    for (size_t i = 0; i < t.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            CHECK(a[i].ch[c].eigenvalues == b[i].ch[c].eigenvalues);
            CHECK(a[i].ch[c].texel == b[i].ch[c].texel);
            CHECK(a[i].ch[c].angular == b[i].ch[c].angular);
        }
}

TEST_CASE("pca: transforms invert") {
    const float rgb[3] = {0.3f, 0.05f, 0.7f};
    for (PcaTransform t : {PcaTransform::LinearRgb, PcaTransform::LogYRatioUV, PcaTransform::YuvOfLogRgb}) {
        float c[3], back[3];
        pca_forward(t, rgb, c);
        pca_inverse(t, c, back);
        for (int i = 0; i < 3; ++i) CHECK(back[i] == Approx(rgb[i]).margin(1e-4));  // the BT.601 constants invert to ~1e-5
    }
    float c[3];
    pca_forward(PcaTransform::LogYRatioUV, rgb, c);
    const float y = 0.299f * 0.3f + 0.587f * 0.05f + 0.114f * 0.7f;
    CHECK(c[0] == Approx(std::log(y + 1e-5f)));
    CHECK(c[1] == Approx((-0.14713f * 0.3f - 0.28886f * 0.05f + 0.436f * 0.7f) / (y + 1e-5f)));
}
