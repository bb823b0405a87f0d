// compress --value-drop-bits (spec 6.10, quantised values): the option through the library and the
// command line, streamed and budgeted, refusals named, and the file decodes to quantised values.
#include <catch2/catch.hpp>

#include <filesystem>

#include "../cli_run.hpp"
#include "btfz/format.hpp"
#include "btfz/info.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/validate.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {
pipeline::CompressParams small_params() {
    pipeline::CompressParams p;
    p.default_ensemble = false;
    p.dicts = 2;
    p.tau = std::array<uint32_t, 3>{20, 6, 6};
    p.tile = {2, 3};
    p.batch = 5;
    return p;
}

// Every value is its patch's scale (the first, largest magnitude) minus a multiple of 2^d bit patterns.
void require_quantised(const Material& m, unsigned d) {
    size_t n = 0;
    for (const auto& ch : m.channels) {
        uint64_t first = 0;
        for (uint16_t c : ch.counts) {
            if (c) {
                const unsigned s = ch.values[first] & 0x7fff;
                for (uint64_t i = first; i < first + c; ++i, ++n) {
                    const unsigned b = ch.values[i] & 0x7fff;
                    REQUIRE(b <= s);
                    REQUIRE((s - b) % (1u << d) == 0);
                    REQUIRE((s - b) >> d <= 127);
                }
            }
            first += c;
        }
    }
    REQUIRE(n > 0);
}
}  // namespace

TEST_CASE("compress value_drop_bits: streamed and budgeted files are 1.3 with LAYQ and decode to quantised values", "[pipeline]") {
    const fs::path d = btfz_cli::scratch("btfz_quantised_", "lib");
    const std::string src = "synth:leather,size=30,sampling=rings:2";
    auto p = small_params();
    p.value_drop_bits = 6;
    const auto r = pipeline::compress(src, (d / "s.btfz").string(), p);
    CHECK(r.streamed);
    const std::string f = (d / "s.btfz").string();
    REQUIRE(validate_file(f).valid());
    CHECK(info_json(f).find("\"version\": \"1.3\"") != std::string::npos);
    const Material a = read_material(f);
    require_quantised(a, 6);

    p.tau.reset();
    p.budget_latents = 24;
    const auto b = pipeline::compress(src, (d / "b.btfz").string(), p);
    CHECK(b.budgeted);
    CHECK(b.bytes <= b.budget_bytes);
    const Material m = read_material((d / "b.btfz").string());
    require_quantised(m, 6);
    // The kept coefficients are exactly what the writer stores: quantising them again changes nothing.
    const Material q = quantise_values(m, 6);
    for (size_t c = 0; c < m.channels.size(); ++c) REQUIRE(q.channels[c].values == m.channels[c].values);
    // The same budget with exact f16 values keeps fewer coefficients.
    p.value_drop_bits = 0;
    const auto e = pipeline::compress(src, (d / "e.btfz").string(), p);
    uint64_t kq = 0, ke = 0;
    for (size_t c = 0; c < 3; ++c) kq += b.channels[c].coefficients, ke += e.channels[c].coefficients;
    CHECK(kq > ke);
    fs::remove_all(d);
}

TEST_CASE("compress value_drop_bits: unset, a budget quantises at d = 8 in the linear space only", "[pipeline]") {
    const fs::path d = btfz_cli::scratch("btfz_quantised_", "default");
    const std::string src = "synth:leather,size=30,sampling=rings:2";
    auto p = small_params();
    p.tau.reset();
    p.budget_latents = 24;
    CHECK(p.drop_bits(false) == 8);
    CHECK(p.drop_bits(true) == 0);
    p.log = false;
    pipeline::compress(src, (d / "lin.btfz").string(), p);
    require_quantised(read_material((d / "lin.btfz").string()), 8);
    p.log = true;
    pipeline::compress(src, (d / "log.btfz").string(), p);
    const std::string j = info_json((d / "log.btfz").string());
    CHECK(j.find("LAYQ") == std::string::npos);
    CHECK(j.find("LAYV") != std::string::npos);
    p.value_drop_bits = 8;  // on request in the log space too
    pipeline::compress(src, (d / "log8.btfz").string(), p);
    require_quantised(read_material((d / "log8.btfz").string()), 8);
    fs::remove_all(d);
}

TEST_CASE("compress value_drop_bits: out of range or with plain streams is refused, naming the parameter", "[pipeline]") {
    auto p = small_params();
    p.value_drop_bits = 11;
    try {
        p.validate();
        FAIL("accepted");
    } catch (const pipeline::ParamError& e) {
        CHECK(e.param() == "value_drop_bits");
    }
    p.value_drop_bits = 4;
    p.stream_encoding = StreamEncoding::Plain;
    try {
        p.validate();
        FAIL("accepted");
    } catch (const pipeline::ParamError& e) {
        CHECK(e.param() == "value_drop_bits");
        CHECK(e.cli_message().find("--value-drop-bits") != std::string::npos);
    }
}

TEST_CASE("btfz compress --value-drop-bits: a v1.3 file, info names the LAYQ values; bad values exit 1", "[pipeline][cli]") {
    const fs::path d = btfz_cli::scratch("btfz_quantised_", "cli");
    const std::string src = "synth:fabric,size=20,sampling=rings:2 --dicts 2 --tau 16,4,4 --tile 2x2 --quiet";
    auto r = btfz_cli::run_in(d, "compress " + src + " --out q.btfz --value-drop-bits 7");
    REQUIRE(r.rc == 0);
    r = btfz_cli::run_in(d, "info q.btfz");
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("btfz 1.3 material") != std::string::npos);
    CHECK(r.out.find("values LAYQ") != std::string::npos);
    r = btfz_cli::run_in(d, "validate q.btfz");
    CHECK(r.rc == 0);
    require_quantised(read_material((d / "q.btfz").string()), 7);
    r = btfz_cli::run_in(d, "compress " + src + " --out x.btfz --value-drop-bits 11");
    CHECK(r.rc == 1);
    CHECK(r.err.find("--value-drop-bits 11") != std::string::npos);
    for (const char* z : {"0", "23", "x"}) {  // the zstd level is checked as strictly
        r = btfz_cli::run_in(d, "compress " + src + " --out x.btfz --zstd-level " + z);
        CHECK(r.rc == 1);
        CHECK(r.err.find("--zstd-level") != std::string::npos);
    }
    r = btfz_cli::run_in(d, "compress " + src + " --out x.btfz --value-drop-bits 3 --stream-encoding plain");
    CHECK(r.rc != 0);
    CHECK(r.err.find("--value-drop-bits") != std::string::npos);
    CHECK(!fs::exists(d / "x.btfz"));
    // Default: exact f16 values, a 1.1 file as before.
    r = btfz_cli::run_in(d, "compress " + src + " --out f.btfz");
    REQUIRE(r.rc == 0);
    CHECK(btfz_cli::run_in(d, "info f.btfz").out.find("btfz 1.1 material") != std::string::npos);
    fs::remove_all(d);
}
