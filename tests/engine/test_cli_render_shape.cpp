// btfz render --shape ... --compare SRC (issue 11): the source is rendered by the same renderer
// (its own direction tables, the spec's angular interpolation), so the original and the decoded
// are rendered identically; PSNR printed, side-by-side PNG written, refusals before any output.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

using btfz_cli::kBtfz;
using btfz_cli::Run;
using btfz_cli::slurp;
// 16 x 16 texels, 7 lights x 7 views (a pole and a ring of 6).
const std::string kSrc = "synth:leather,size=16,sampling=rings:2";

Run run_in(const fs::path& dir, const std::string& args) { return btfz_cli::run_in(dir, args, "/dev/null", 120); }
fs::path scratch(const char* name) { return btfz_cli::scratch("btfz_rshape_", name); }
// A number of a flat JSON report; NaN when absent.
double json_number(const std::string& j, const std::string& key) {
    const size_t at = j.find("\"" + key + "\": ");
    return at == std::string::npos ? NAN : std::strtod(j.c_str() + at + key.size() + 4, nullptr);
}
bool png_size(const fs::path& p, uint32_t& w, uint32_t& h) {
    const std::string b = slurp(p);
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (b.size() < 33 || std::memcmp(b.data(), sig, 8) != 0 || b.compare(12, 4, "IHDR") != 0) return false;
    auto be32 = [&](size_t o) {
        return uint32_t((unsigned char)b[o]) << 24 | uint32_t((unsigned char)b[o + 1]) << 16 | uint32_t((unsigned char)b[o + 2]) << 8 |
               uint32_t((unsigned char)b[o + 3]);
    };
    w = be32(16);
    h = be32(20);
    return true;
}
// Nearly lossless: 2x2 patches, one dictionary, every coefficient it needs.
std::string lossless_material(const fs::path& d) {
    const Run r = run_in(d, "compress " + kSrc + " --dicts 1 --tau 196,196,196 --patch 2x2 --quiet --out m.btfz");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    return (d / "m.btfz").string();
}
}  // namespace

TEST_CASE("cli render shape: a plane seen from above, compared, is the source up to compression error") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("plane");
    const std::string m = lossless_material(d);
    // The file's own error at the pole pair, the yardstick.
    Run r = run_in(d, "render " + m + " --light 0 --view 0 --compare " + kSrc + " --cpu --json --out flat.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    const double flat_psnr = json_number(r.out, "psnr_db");
    CHECK(flat_psnr > 40);
    r = run_in(d, "render " + m + " --shape plane --light-dir 0,0 --view-dir 0,0 --size 30x30 --compare " + kSrc +
                      " --error-map err.exr --cpu --json --out plane.exr");
    INFO(r.out << r.err);
    REQUIRE(r.rc == 0);
    CHECK(json_number(r.out, "source_pairs") == 1);  // light and view at the table's pole
    const double psnr = json_number(r.out, "psnr_db");
    CHECK(psnr == Approx(flat_psnr).margin(3));  // the same texels, shown at other pixel counts
    // The rendered original is the source's pole image, texel for texel, where the plane is seen.
    const auto src = io::open_source(kSrc);
    std::vector<float> img(3 * 16 * 16);
    src->read_image(0, 0, img.data());
    const io::ExrImage dec = io::read_exr_rgb((d / "plane.exr").string()), err = io::read_exr_rgb((d / "err.exr").string());
    REQUIRE(err.width == 30);
    double worst = 0;
    size_t inside = 0;
    for (uint32_t py = 0; py < 30; ++py)
        for (uint32_t px = 0; px < 30; ++px) {
            const double x = ((px + 0.5) / 30 * 2 - 1) * 1.5, y = (1 - (py + 0.5) / 30 * 2) * 1.5;
            if (std::fabs(x) > 1 || std::fabs(y) > 1) {
                for (int c = 0; c < 3; ++c) CHECK(err.data[c * 900 + py * 30 + px] == 0.f);
                continue;
            }
            ++inside;
            const uint32_t tx = std::min(15u, uint32_t((x + 1) / 2 * 16)), ty = std::min(15u, uint32_t((1 - y) / 2 * 16));
            for (int c = 0; c < 3; ++c) {
                const size_t i = c * 900 + py * 30 + px;
                // The error map holds |decoded - original|, so the rendered original is decoded
                // -/+ error; one of them is the source's texel, up to the float rounding of
                // exp(log(x + eps)) - eps.
                const float s = img[(c * 16 + ty) * 16 + tx];
                const double e = std::min(std::fabs(dec.data[i] - err.data[i] - s), std::fabs(dec.data[i] + err.data[i] - s));
                worst = std::max(worst, e / std::max(1e-3, double(std::fabs(s))));
                CHECK(std::fabs(dec.data[i] - s) < 0.02 * std::fabs(s) + 1e-3);  // compression error only
            }
        }
    CHECK(inside == 20 * 20);
    CHECK(worst < 1e-4);
}

TEST_CASE("cli render shape: --side-by-side on a sphere writes original | decoded | error with the PSNR") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("side");
    const std::string m = lossless_material(d);
    Run r = run_in(d, "render " + m + " --shape sphere --light-dir 30,40 --view-dir 20,100 --size 64x48 --compare " + kSrc +
                          " --side-by-side --cpu --out s.png");
    INFO(r.out << r.err);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("(original | decoded | error)") != std::string::npos);
    CHECK(r.out.find("PSNR") != std::string::npos);
    CHECK(r.out.find("rendered the same way") != std::string::npos);
    uint32_t w = 0, h = 0;
    REQUIRE(png_size(d / "s.png", w, h));
    // Panels scaled by ceil(256 / 48) = 6: three of 384 x 288, gaps of 4, a colour bar of 24.
    CHECK(h == 288);
    CHECK(w == 3 * 384 + 24 + 3 * 4);
    r = run_in(d, "render " + m + " --shape sphere --light-dir 30,40 --view-dir 20,100 --size 64x48 --compare " + kSrc +
                      " --side-by-side --cpu --json --out s2.png");
    REQUIRE(r.rc == 0);
    CHECK(r.out.front() == '{');
    CHECK(json_number(r.out, "psnr_db") > 40);
    CHECK(json_number(r.out, "source_pairs") > 4);  // the sphere's pixels see many pairs
    CHECK(r.out.find("\"format\": \"png-side-by-side\"") != std::string::npos);
    // Any directions without a shape compare the same way.
    r = run_in(d, "render " + m + " --light-dir 30,40 --view-dir 20,100 --compare " + kSrc + " --cpu --json --out flat.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(json_number(r.out, "psnr_db") > 40);
}

TEST_CASE("cli render shape: refusals come before any output") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("refuse");
    const std::string m = lossless_material(d);
    const std::string shape = "render " + m + " --shape sphere --light-dir 30,40 --view-dir 20,100 ";
    Run r = run_in(d, shape + "--compare synth:leather,size=17,sampling=rings:2 --out a.png");
    CHECK(r.rc == 3);  // a source of another size
    CHECK(r.err.find("17x17") != std::string::npos);
    r = run_in(d, shape + "--compare missing_dir/none.btf --out b.png");
    CHECK(r.rc == 2);
    CHECK(run_in(d, shape + "--side-by-side --out c.png").rc == 1);  // no original
    CHECK(run_in(d, shape + "--compare " + kSrc + " --side-by-side --out c.exr").rc == 1);  // a PNG named .exr
    for (const char* f : {"a.png", "b.png", "c.png", "c.exr"}) CHECK_FALSE(fs::exists(d / f));
}

TEST_CASE("cli render: --crop writes and measures only its window, the same pixels as the whole render") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("crop");
    const std::string m = lossless_material(d);
    const std::string pair = "render " + m + " --light 3 --view 5 --cpu ";
    Run r = run_in(d, pair + "--out whole.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    r = run_in(d, pair + "--crop 5,3,7,9 --compare " + kSrc + " --json --out part.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("\"crop\": [5, 3, 7, 9]") != std::string::npos);
    CHECK(json_number(r.out, "width") == 7);
    CHECK(json_number(r.out, "height") == 9);
    CHECK(json_number(r.out, "psnr_db") > 40);
    const io::ExrImage whole = io::read_exr_rgb((d / "whole.exr").string()), part = io::read_exr_rgb((d / "part.exr").string());
    REQUIRE(whole.width == 16);
    REQUIRE(part.width == 7);
    REQUIRE(part.height == 9);
    size_t same = 0;
    for (uint32_t y = 0; y < 9; ++y)
        for (uint32_t x = 0; x < 7; ++x)
            for (int c = 0; c < 3; ++c)
                same += part.data[(size_t(c) * 9 + y) * 7 + x] == whole.data[(size_t(c) * 16 + y + 3) * 16 + x + 5];  // planar
    CHECK(same == 7 * 9 * 3);
    // A side-by-side of the window: panels scaled by ceil(256 / 9) = 16 (the most), 112 x 144 each.
    r = run_in(d, pair + "--crop 5,3,7,9 --compare " + kSrc + " --side-by-side --out part.png");
    REQUIRE(r.rc == 0);
    uint32_t w = 0, h = 0;
    REQUIRE(png_size(d / "part.png", w, h));
    CHECK(h == 144);
    CHECK(w == 3 * 112 + 8 + 3 * 4);
    // Windows that leave the image or are empty, and malformed ones: usage errors, nothing written.
    for (const char* bad : {"10,0,7,9", "0,0,0,4", "0,15,16,2", "1,2,3", "a,b,c,d", "-1,0,4,4", "0,0,4,4,4"}) {
        r = run_in(d, pair + "--crop " + bad + " --out bad.exr");
        INFO(bad << ": " << r.err);
        CHECK(r.rc == 1);
        CHECK(r.err.find("crop") != std::string::npos);
    }
    CHECK_FALSE(fs::exists(d / "bad.exr"));
}
