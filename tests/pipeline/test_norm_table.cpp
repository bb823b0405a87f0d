// compress norm_table (spec 6.12, the f16 normalisation table NRMH of container 1.4): the default with
// a budget, the encoder normalising with the rounded statistics so that the file decodes to what it
// encoded, unbudgeted files unchanged, and the command-line switch.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "../cli_run.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/info.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/reader.hpp"
#include "btfz/validate.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {
const char* const kSrc = "synth:leather,size=30,sampling=rings:2";

pipeline::CompressParams small_params() {
    pipeline::CompressParams p;
    p.default_ensemble = false;
    p.dicts = 2;
    p.tau = std::array<uint32_t, 3>{20, 6, 6};
    p.tile = {2, 3};
    p.batch = 5;
    return p;
}

bool has_chunk(const std::string& file, uint32_t type) {
    const auto r = Reader::open_file(file);
    for (const ChunkInfo& c : r->chunks())
        if (c.type == type) return true;
    return false;
}
uint16_t minor_of(const std::string& file) { return Reader::open_file(file)->header().minor; }
}  // namespace

TEST_CASE("compress norm_table: a budget writes NRMH (1.4), encoded with the rounded statistics it stores", "[pipeline]") {
    const fs::path d = btfz_cli::scratch("btfz_normtable_", "budget");
    auto p = small_params();
    p.tau.reset();
    p.budget_latents = 24;
    REQUIRE(p.norm_encoding() == NormTable::F16);
    const std::string f = (d / "b.btfz").string();
    const auto r = pipeline::compress(kSrc, f, p);
    CHECK(r.budgeted);
    CHECK(r.bytes <= r.budget_bytes);
    REQUIRE(validate_file(f).valid());
    CHECK(minor_of(f) == layout::kVersionMinorNormHalf);
    CHECK(has_chunk(f, layout::kNRMH));
    CHECK(!has_chunk(f, layout::kNORM));
    CHECK(info_json(f).find("\"settings\": {") != std::string::npos);
    CHECK(info_json(f).find("\"norm_table\": \"f16\"") != std::string::npos);  // recorded in the settings

    // The file's table is the source's statistics rounded to f16, and they are not f16 numbers already.
    const Material back = read_material(f);
    const auto src = io::open_source(kSrc);
    const Preprocess exact = io::compute_statistics(*src, io::PreprocessOptions{});
    const Preprocess half = norm_table_f16(exact);
    CHECK(back.pre.mean == half.mean);
    CHECK(back.pre.stddev == half.stddev);
    size_t moved = 0;
    for (size_t j = 0; j < exact.mean.size(); ++j) moved += exact.mean[j] != half.mean[j];
    CHECK(moved > exact.mean.size() / 2);

    // The reported error is the decoded file against the source normalised by the file's own table:
    // every texel inside the image, every pair, through the format's Evaluator.
    const io::PatchStream stream(*src, back.pre, back.m1, back.m2);
    const Shape shape = back.shape();
    const uint32_t P = back.patch_count();
    std::vector<float> X[3];
    for (auto& x : X) x.resize(size_t(P) * shape.size());
    stream.read(0, P, X[0].data(), X[1].data(), X[2].data());
    const Evaluator ev(back);
    for (size_t c = 0; c < 3; ++c) {
        double err = 0;
        uint64_t n = 0;
        for (uint32_t y = 0; y < back.height; ++y)
            for (uint32_t x = 0; x < back.width; ++x)
                for (uint32_t v = 0; v < shape.nV; ++v)
                    for (uint32_t l = 0; l < shape.nL; ++l) {
                        const uint32_t q = x / back.m1 + back.patches_x() * (y / back.m2);
                        const double want = X[c][size_t(q) * shape.size() + shape.index(x % back.m1, y % back.m2, l, v)];
                        const double got = ev.value(uint32_t(c), x, y, l, v);
                        err += (want - got) * (want - got);
                        ++n;
                    }
        INFO("channel " << c << ": evaluator MSE " << err / double(n) << ", reported " << r.channels[c].error);
        CHECK(r.channels[c].error == Approx(err / double(n)).epsilon(1e-4));
    }
    fs::remove_all(d);
}

TEST_CASE("compress norm_table: unbudgeted files keep NORM byte for byte; either table on request", "[pipeline]") {
    const fs::path d = btfz_cli::scratch("btfz_normtable_", "streamed");
    auto p = small_params();
    REQUIRE(p.norm_encoding() == NormTable::F32);
    const std::string a = (d / "a.btfz").string(), b = (d / "b.btfz").string(), h = (d / "h.btfz").string();
    pipeline::compress(kSrc, a, p);
    p.norm_table = NormTable::F32;
    pipeline::compress(kSrc, b, p);
    CHECK(fs::file_size(a) == fs::file_size(b));
    CHECK(Reader::open_file(a)->header().file_bytes == Reader::open_file(b)->header().file_bytes);
    {
        std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
        const std::string sa((std::istreambuf_iterator<char>(fa)), {}), sb((std::istreambuf_iterator<char>(fb)), {});
        CHECK(sa == sb);
    }
    CHECK(minor_of(a) == layout::kVersionMinorLayered);
    CHECK(has_chunk(a, layout::kNORM));
    CHECK(!has_chunk(a, layout::kNRMH));
    const Material ma = read_material(a);
    size_t exact = 0;
    for (float m : ma.pre.mean) exact += half_to_float(float_to_half(m)) == m;
    CHECK(exact < ma.pre.mean.size());  // not rounded

    p.norm_table = NormTable::F16;  // streamed, on request: a 1.4 file, about half the table's bytes
    const auto r = pipeline::compress(kSrc, h, p);
    CHECK(r.streamed);
    REQUIRE(validate_file(h).valid());
    CHECK(minor_of(h) == layout::kVersionMinorNormHalf);
    CHECK(has_chunk(h, layout::kNRMH));
    const Material mh = read_material(h);
    CHECK(mh.pre.mean == norm_table_f16(ma.pre).mean);
    CHECK(fs::file_size(h) < fs::file_size(a));

    // With a budget, F32 on request: NORM; in the linear space the 1.3 of the quantised values, in
    // the log space exact values (no quantisation by default there) and the 1.1 of layered streams.
    auto q = small_params();
    q.tau.reset();
    q.budget_latents = 24;
    q.norm_table = NormTable::F32;
    const std::string g = (d / "g.btfz").string();
    pipeline::compress(kSrc, g, q);
    CHECK(minor_of(g) == layout::kVersionMinorLayered);
    CHECK(has_chunk(g, layout::kNORM));
    q.log = false;
    pipeline::compress(kSrc, g, q);
    CHECK(minor_of(g) == layout::kVersionMinorQuantised);
    CHECK(has_chunk(g, layout::kNORM));
    fs::remove_all(d);
}

TEST_CASE("btfz compress --norm-table f32|f16: info names the table; a bad value exits 1", "[pipeline][cli]") {
    const fs::path d = btfz_cli::scratch("btfz_normtable_", "cli");
    const std::string src = "synth:fabric,size=20,sampling=rings:2 --dicts 2 --tau 16,4,4 --tile 2x2 --quiet";
    auto r = btfz_cli::run_in(d, "compress " + src + " --out h.btfz --norm-table f16");
    REQUIRE(r.rc == 0);
    r = btfz_cli::run_in(d, "info h.btfz");
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("btfz 1.4 material") != std::string::npos);
    CHECK(r.out.find("per-angle normalisation (NRMH f16 byte planes, ") != std::string::npos);
    CHECK(btfz_cli::run_in(d, "validate h.btfz").rc == 0);
    r = btfz_cli::run_in(d, "compress " + src + " --out f.btfz --norm-table f32");
    REQUIRE(r.rc == 0);
    CHECK(btfz_cli::run_in(d, "info f.btfz").out.find("(NORM f32, ") != std::string::npos);
    r = btfz_cli::run_in(d, "compress " + src + " --out x.btfz --norm-table f64");
    CHECK(r.rc == 1);
    CHECK(r.err.find("--norm-table 'f64'") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    // A budget that the f32 table alone exceeds: the refusal names the f16 table.
    r = btfz_cli::run_in(d, "compress synth:fabric,size=20,sampling=rings:2 --dicts 2 --tile 2x2 --quiet --out x.btfz "
                            "--budget-bytes 2000 --norm-table f32");
    CHECK(r.rc != 0);
    CHECK(r.err.find("(--norm-table f16)") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    r = btfz_cli::run_in(d, "compress --help");
    CHECK(r.out.find("--norm-table f32|f16") != std::string::npos);
    fs::remove_all(d);
}
