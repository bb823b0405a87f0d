// The command-line conventions of issue 11 through the btfz binary: help and version on every
// command, unknown options, '-' as stdin, JSON-only stdout, one exit code per refusal, FIFOs
// refused at once, no partial outputs, stale temporaries cleaned, PNG pictures, export --all.
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "cli_run.hpp"
#include "btfz/format.hpp"
#include "btfz/io/exr.hpp"
#include "btfz/io/source.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {

using btfz_cli::kBtfz;
using btfz_cli::Run;
using btfz_cli::slurp;
const char* kCommands[] = {"compress", "train", "info",   "validate",         "plan",    "export",
                           "render",   "compare", "import-sparsebtf", "devices", "bench"};

Run run_in(const fs::path& dir, const std::string& args, const std::string& stdin_from = "/dev/null") {
    return btfz_cli::run_in(dir, args, stdin_from, 60);
}
fs::path scratch(const char* name) { return btfz_cli::scratch("btfz_conv_", name); }

// A strict JSON reader that only says whether the text is one JSON value (RFC 8259) and nothing else.
struct Json {
    const std::string& s;
    size_t i = 0;
    void ws() {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\n' || s[i] == '\r' || s[i] == '\t')) ++i;
    }
    bool lit(const char* w) {
        const size_t n = std::strlen(w);
        if (s.compare(i, n, w) != 0) return false;
        i += n;
        return true;
    }
    bool str() {
        if (i >= s.size() || s[i] != '"') return false;
        for (++i; i < s.size(); ++i) {
            const unsigned char c = s[i];
            if (c == '"') return ++i, true;
            if (c < 0x20) return false;
            if (c == '\\') {
                if (++i >= s.size()) return false;
                if (s[i] == 'u') {
                    for (int k = 0; k < 4; ++k)
                        if (++i >= s.size() || !std::isxdigit((unsigned char)s[i])) return false;
                } else if (!std::strchr("\"\\/bfnrt", s[i])) {
                    return false;
                }
            }
        }
        return false;
    }
    bool num() {
        const size_t b = i;
        if (i < s.size() && s[i] == '-') ++i;
        if (i >= s.size() || !std::isdigit((unsigned char)s[i])) return false;
        if (s[i] == '0') ++i;
        else while (i < s.size() && std::isdigit((unsigned char)s[i])) ++i;
        if (i < s.size() && s[i] == '.') {
            if (++i >= s.size() || !std::isdigit((unsigned char)s[i])) return false;
            while (i < s.size() && std::isdigit((unsigned char)s[i])) ++i;
        }
        if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
            ++i;
            if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
            if (i >= s.size() || !std::isdigit((unsigned char)s[i])) return false;
            while (i < s.size() && std::isdigit((unsigned char)s[i])) ++i;
        }
        return i > b;
    }
    bool value(int depth = 0) {
        if (depth > 64) return false;
        ws();
        if (i >= s.size()) return false;
        const char c = s[i];
        if (c == '{' || c == '[') {
            const char close = c == '{' ? '}' : ']';
            ++i;
            ws();
            if (i < s.size() && s[i] == close) return ++i, true;
            while (true) {
                if (c == '{') {
                    ws();
                    if (!str()) return false;
                    ws();
                    if (i >= s.size() || s[i++] != ':') return false;
                }
                if (!value(depth + 1)) return false;
                ws();
                if (i >= s.size()) return false;
                if (s[i] == ',') { ++i; continue; }
                if (s[i] == close) return ++i, true;
                return false;
            }
        }
        if (c == '"') return str();
        if (c == 't') return lit("true");
        if (c == 'f') return lit("false");
        if (c == 'n') return lit("null");
        return num();
    }
};
bool is_json(const std::string& text) {
    Json j{text};
    if (!j.value()) return false;
    j.ws();
    return j.i == text.size();
}

// PNG signature and IHDR: width, height, bit depth 8, colour type 2 (RGB).
bool png_rgb8(const fs::path& p, uint32_t& w, uint32_t& h) {
    const std::string b = slurp(p);
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (b.size() < 33 || std::memcmp(b.data(), sig, 8) != 0 || b.compare(12, 4, "IHDR") != 0) return false;
    auto be32 = [&](size_t o) {
        return uint32_t((unsigned char)b[o]) << 24 | uint32_t((unsigned char)b[o + 1]) << 16 |
               uint32_t((unsigned char)b[o + 2]) << 8 | uint32_t((unsigned char)b[o + 3]);
    };
    w = be32(16);
    h = be32(20);
    return b[24] == 8 && b[25] == 2;
}

size_t count_files(const fs::path& d, const std::string& ext = "") {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(d))
        n += e.is_regular_file() && (ext.empty() || e.path().extension() == ext);
    return n;
}

const std::string kSynth = "synth:stone,size=12x9,sampling=small";
// A small RGB material (12 x 9 texels, 25 x 25 directions) in `d`.
std::string small_material(const fs::path& d) {
    const std::string m = (d / "m.btfz").string();
    const Run r = run_in(d, "compress " + kSynth + " --dicts 2 --tau 20 --patch 6x3 --quiet --out " + m);
    INFO(r.err);
    REQUIRE(r.rc == 0);
    return m;
}
}  // namespace

TEST_CASE("cli conventions: -h, --help and --version on every command, btfz help") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("help");
    const Run top = run_in(d, "--version");
    REQUIRE(top.rc == 0);
    REQUIRE(top.out.rfind("btfz ", 0) == 0);
    for (const char* c : kCommands) {
        INFO(c);
        // -h wins over missing required options (compress, export, render, import-sparsebtf said
        // "missing required option --out" before).
        const Run h = run_in(d, std::string(c) + " -h");
        INFO(h.err);
        CHECK(h.rc == 0);
        CHECK(h.out.find("btfz") != std::string::npos);
        CHECK(h.err.find("missing required option") == std::string::npos);
        const Run l = run_in(d, std::string(c) + " --help");
        CHECK(l.rc == 0);
        CHECK(l.out == h.out);
        const Run g = run_in(d, std::string("help ") + c);
        CHECK(g.rc == 0);
        CHECK(g.out == h.out);
        // --version on a subcommand: the program's version, whatever else is on the line.
        const Run v = run_in(d, std::string(c) + " --out x --version");
        CHECK(v.rc == 0);
        CHECK(v.out == top.out);
    }
    const Run list = run_in(d, "help");
    CHECK(list.rc == 0);
    for (const char* c : kCommands) CHECK(list.out.find(std::string("  ") + c + " ") != std::string::npos);
    CHECK(run_in(d, "help frobnicate").rc == 1);
    // A subcommand's own help: bench train -h is bench train's, not bench's.
    const Run bt = run_in(d, "bench train -h");
    CHECK(bt.rc == 0);
    CHECK(bt.out.find("btfz bench train") != std::string::npos);
    CHECK(count_files(d) == 0);
}

TEST_CASE("cli conventions: an unknown option says so, with or without a value") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("unknown");
    const std::string m = small_material(d);
    const std::string cases[] = {"info --bogus",
                                 "info --bogus " + m,
                                 "validate " + m + " --bogus 3",
                                 "plan --size 8x8 --bogus",
                                 "render " + m + " --light 0 --view 0 --out r.exr --bogus",
                                 "export " + kSynth + " --light 0 --view 0 --out e.exr --bogus 1",
                                 "import-sparsebtf --bogus"};
    for (const auto& c : cases) {
        const Run r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 1);
        CHECK(r.err.find("unknown option --bogus") != std::string::npos);
    }
    Run r = run_in(d, "info -x " + m);
    CHECK(r.rc == 1);
    CHECK(r.err.find("unknown option -x") != std::string::npos);
    // A known option at the end without its value still says what is missing.
    r = run_in(d, "render " + m + " --light 0 --view 0 --out");
    CHECK(r.rc == 1);
    CHECK(r.err.find("option --out needs a value") != std::string::npos);
    CHECK(count_files(d) == 1);  // m.btfz only
}

TEST_CASE("cli conventions: '-' is stdin for info and validate, and --out - writes no file named '-'") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("stdin");
    const std::string m = small_material(d);
    const Run a = run_in(d, "info " + m), b = run_in(d, "info -", m);
    REQUIRE(a.rc == 0);
    CHECK(b.rc == 0);
    CHECK(b.out == a.out);
    const Run j = run_in(d, "info --json -", m);
    CHECK(j.rc == 0);
    CHECK(j.out == run_in(d, "info --json " + m).out);
    Run v = run_in(d, "validate -", m);
    CHECK(v.rc == 0);
    CHECK(v.out.find("<stdin>: valid") != std::string::npos);
    {
        std::ofstream f(d / "junk.btfz", std::ios::binary);
        f << "not a btfz file";
    }
    v = run_in(d, "validate -", (d / "junk.btfz").string());
    CHECK(v.rc == 3);
    CHECK(run_in(d, "info -", (d / "junk.btfz").string()).rc == 3);
    fs::remove(d / "junk.btfz");
    // stdin is read into memory up to 1 GiB, then refused (an endless stream must not grow forever).
    {
        const std::string cmd = "head -c 1074790400 /dev/zero | timeout 60 " + kBtfz + " info - > /dev/null 2> '" + (d / "e.log").string() + "'";
        const int st = std::system(cmd.c_str());
        CHECK((WIFEXITED(st) && WEXITSTATUS(st) == 1));
        CHECK(slurp(d / "e.log").find("more than 1024 MiB") != std::string::npos);
        fs::remove(d / "e.log");
    }
    for (const std::string& c : std::vector<std::string>{"render " + m + " --light 0 --view 0 --out -", "export " + kSynth + " --light 0 --view 0 --out -",
                                "export " + kSynth + " --all --out -"}) {
        const Run r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 1);
        CHECK(r.err.find("--out -") != std::string::npos);
        CHECK_FALSE(fs::exists(d / "-"));
    }
    CHECK(count_files(d) == 1);
}

TEST_CASE("cli conventions: --json prints one JSON value and nothing else on stdout") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("json");
    const std::string m = small_material(d);
    const std::string cases[] = {
        "info --json " + m,
        "validate --json " + m,
        "plan --size 400x400 --patch 10x10 --sampling ubo2014 --dicts 8 --tau 64 --json",
        "render " + m + " --light 2 --view 3 --json --out r.exr",  // printed a text line first before
        "render " + m + " --light 2 --view 3 --compare " + kSynth + " --json --out r2.png",
        "render " + m + " --light 2 --view 3 --compare " + kSynth + " --side-by-side --json --out s.png",
        "export " + kSynth + " --light 1 --view 2 --json --out e.exr",
        "export " + kSynth + " --all --json --out folder",
        "export " + kSynth + " --contact-sheet --grid 2 --json --out sheet.png",
        "devices --json",
    };
    for (const auto& c : cases) {
        const Run r = run_in(d, c);
        INFO(c << "\nstdout: " << r.out << "\nstderr: " << r.err);
        CHECK(r.rc == 0);
        CHECK(is_json(r.out));
    }
    // The checker itself rejects what used to come out.
    CHECK_FALSE(is_json("r.exr: 12 x 9, light 2, view 3\n{\"snr_db\": 1}\n"));
    CHECK_FALSE(is_json("{\"settings\": \"{\"a\": 1\"}"));
    CHECK(is_json("{\"a\": [1, -2.5e3, true, null, \"x\\n\"], \"b\": {}}\n"));
}

TEST_CASE("cli conventions: info --json of an ensemble written by btfz train is valid JSON (long training metadata)") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("trainjson");
    Run r = run_in(d, "train --input synth:fabric,size=16 --patch 2x2 --tau 4 --dicts 2 --max-iterations 2 --max-rounds 2 "
                      "--out ens.btfz");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    const EnsembleSet set = read_ensemble((d / "ens.btfz").string());
    CHECK(set.training_json.size() > 512);  // longer than the 512-byte buffer that cut it before
    r = run_in(d, "info --json ens.btfz");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(is_json(r.out));
    CHECK(r.out.find("per_round") != std::string::npos);
}

TEST_CASE("cli conventions: a FIFO, device or folder is refused at once, exit 2") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("fifo");
    REQUIRE(::mkfifo((d / "pipe").c_str(), 0600) == 0);
    const auto t0 = std::chrono::steady_clock::now();
    for (const std::string& c : std::vector<std::string>{"info pipe", "validate pipe", "info --json pipe", "validate /dev/null", "info /dev/zero",
                                "validate " + d.string(), "render pipe --light 0 --view 0 --out r.exr",
                                "export pipe --light 0 --view 0 --out e.exr"}) {
        const Run r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 2);  // 124 if it blocked until the timeout
        CHECK(r.err.find("not a regular file") != std::string::npos);
    }
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30));
    CHECK(count_files(d) == 0);
}

TEST_CASE("cli conventions: render --compare writes nothing when the compare step fails") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("cmpfail");
    const std::string m = small_material(d);
    struct Bad { std::string src; int rc; std::string says; };
    const Bad cases[] = {
        {"synth:stone,size=13x9,sampling=small", 3, "13x9 texels"},  // another size
        {"synth:stone,size=12x9,sampling=rings:3", 3, "directions"},  // other direction tables
        {(d / "missing.btf").string(), 2, "missing.btf"},             // no such source
    };
    for (const auto& b : cases)
        for (const std::string& extra : std::vector<std::string>{" --out r.exr", " --out r.png --error-map e.exr", " --side-by-side --out s.png"}) {
            const Run r = run_in(d, "render " + m + " --light 0 --view 0 --compare " + b.src + extra);
            INFO(b.src << extra << "\n" << r.err);
            CHECK(r.rc == b.rc);
            CHECK(r.err.find(b.says) != std::string::npos);
            CHECK(count_files(d) == 1);  // m.btfz only: no render, no error map, no temporary
        }
}

TEST_CASE("cli conventions: --out naming an input is refused and the input is kept") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("outin");
    const std::string m = small_material(d);
    const std::string before = slurp(m);
    for (const std::string& c : std::vector<std::string>{"render m.btfz --light 0 --view 0 --out m.btfz", "render ./m.btfz --light 0 --view 0 --out " + m,
                                "render m.btfz --light 0 --view 0 --compare " + kSynth + " --out r.exr --error-map ./m.btfz",
                                "export m.btfz --light 0 --view 0 --out " + m}) {
        const Run r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 1);
        CHECK(r.err.find("is also an input") != std::string::npos);
    }
    CHECK(slurp(m) == before);
    // compress and train too, checked before they start (the ensemble was replaced, exit 0, before).
    Run r = run_in(d, "train --input " + kSynth + " --patch 2x2 --tau 4 --dicts 2 --max-iterations 1 --max-rounds 1 --out ens.btfz");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    const std::string ens = slurp(d / "ens.btfz");
    for (const std::string& c : std::vector<std::string>{"compress " + kSynth + " --ensemble ens.btfz --tau 4 --quiet --out ens.btfz",
                                                         "compress " + kSynth + " --ensemble=ens.btfz --tau 4 --quiet --out ./ens.btfz",
                                                         "compress m.btfz --dicts 2 --tau 4 --quiet --out m.btfz",
                                                         "train --input m.btfz --tau 4 --dicts 2 --out m.btfz"}) {
        r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 1);
        CHECK(r.err.find("is also an input") != std::string::npos);
    }
    CHECK(slurp(d / "ens.btfz") == ens);
    CHECK(slurp(m) == before);
    CHECK(count_files(d) == 2);
}

TEST_CASE("cli conventions: the same refusal exits the same from render and export") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("codes");
    Run r = run_in(d, "compress " + kSynth + " --dicts 2 --tau 10 --patch 6x3 --channels U,V --quiet --out uv.btfz");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    // Channels U V only: exit 3 (the input does not hold what is asked) from both (3 and 4 before).
    r = run_in(d, "render uv.btfz --light 0 --view 0 --out r.exr");
    CHECK(r.rc == 3);
    CHECK(r.err.find("U V only") != std::string::npos);
    r = run_in(d, "export uv.btfz --light 0 --view 0 --out e.exr");
    CHECK(r.rc == 3);
    CHECK(r.err.find("only channel(s) U, V") != std::string::npos);
    CHECK(run_in(d, "export uv.btfz --all --out all").rc == 3);
    // A missing input: exit 2 from each command that reads one.
    for (const std::string& c : std::vector<std::string>{"info none.btfz", "validate none.btfz", "render none.btfz --light 0 --view 0 --out r.exr",
                                "export none.btf --light 0 --view 0 --out e.exr", "export none.btf --all --out all"})
        CHECK(run_in(d, c).rc == 2);
    // An output that cannot be written: exit 2, before any work (train and compress included).
    for (const std::string& c : std::vector<std::string>{"render uv.btfz --light 0 --view 0 --out no/such/r.png",
                                                         "export " + kSynth + " --light 0 --view 0 --out no/such/e.exr",
                                                         "export " + kSynth + " --all --out no/such/all",
                                                         "compress " + kSynth + " --dicts 2 --tau 4 --quiet --out no/such/m.btfz",
                                                         "train --input " + kSynth + " --tau 4 --dicts 2 --out no/such/e.btfz"}) {
        r = run_in(d, c);
        INFO(c << "\n" << r.err);
        CHECK(r.rc == 2);
        CHECK(r.err.find("folder no/such does not exist") != std::string::npos);
    }
    // A corrupt .btfz: exit 3 from each.
    {
        std::ofstream f(d / "bad.btfz", std::ios::binary);
        f << "BTFZ and then nothing useful";
    }
    for (const std::string& c : std::vector<std::string>{"info bad.btfz", "validate bad.btfz", "render bad.btfz --light 0 --view 0 --out r.exr"})
        CHECK(run_in(d, c).rc == 3);
    CHECK(count_files(d) == 2);  // uv.btfz, bad.btfz
    CHECK_FALSE(fs::exists(d / "all"));
}

TEST_CASE("cli conventions: stale temporaries of dead writers are removed by the next write") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("stale");
    // A PID that is certainly dead: a child that has exited and been reaped.
    const pid_t child = ::fork();
    if (child == 0) ::_exit(0);
    REQUIRE(child > 0);
    ::waitpid(child, nullptr, 0);
    const std::string dead = std::to_string(child), alive = std::to_string(::getpid());
    auto plant = [&](const std::string& name, bool old) {
        std::ofstream(d / name) << "partial";
        if (old) fs::last_write_time(d / name, fs::file_time_type::clock::now() - std::chrono::hours(2));
    };
    for (const std::string& target : std::vector<std::string>{"m.btfz", "r.exr", "f.btfz"}) {
        plant(target + ".tmp-" + dead + "-0", true);    // killed writer: removed
        plant(target + ".tmp-" + dead + "-17", true);   // removed
        plant(target + ".tmp-" + alive + "-900", true); // a live writer (this test): kept
        plant(target + ".tmp-" + dead + "-1", false);   // touched just now: kept (maybe another machine)
        plant(target + ".tmp-" + dead + "-x", true);    // not our pattern: kept
        plant("other.btfz.tmp-" + dead + "-0", true);   // another target: kept
    }
    // m.btfz and r.exr through the io library's writer (compress, render), f.btfz through the format
    // library's (write_material, here in this process).
    Run r = run_in(d, "compress " + kSynth + " --dicts 2 --tau 10 --patch 6x3 --quiet --out m.btfz");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    r = run_in(d, "render m.btfz --light 0 --view 0 --quiet --out r.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    write_material((d / "f.btfz").string(), read_material((d / "m.btfz").string()));
    for (const std::string& target : std::vector<std::string>{"m.btfz", "r.exr", "f.btfz"}) {
        INFO(target);
        CHECK(fs::exists(d / target));
        CHECK_FALSE(fs::exists(d / (target + ".tmp-" + dead + "-0")));
        CHECK_FALSE(fs::exists(d / (target + ".tmp-" + dead + "-17")));
        CHECK(fs::exists(d / (target + ".tmp-" + alive + "-900")));
        CHECK(fs::exists(d / (target + ".tmp-" + dead + "-1")));
        CHECK(fs::exists(d / (target + ".tmp-" + dead + "-x")));
    }
    CHECK(fs::exists(d / ("other.btfz.tmp-" + dead + "-0")));
}

TEST_CASE("cli conventions: PNG pictures from render and export, export --all") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("png");
    const std::string m = small_material(d);
    uint32_t w = 0, h = 0;
    // --out x.png is a PNG, never EXR bytes; pixel (x, y) = texel (x, y).
    Run r = run_in(d, "render " + m + " --light 2 --view 3 --quiet --out r.png");
    REQUIRE(r.rc == 0);
    CHECK(r.out.empty());  // --quiet
    REQUIRE(png_rgb8(d / "r.png", w, h));
    CHECK(w == 12);
    CHECK(h == 9);
    CHECK(run_in(d, "render " + m + " --light 2 --view 3 --png --out r.exr").rc == 1);  // --png names its file .png
    // Side by side: three panels of 12 x 9 scaled by min(16, ceil(256 / 9)) = 16 to 192 x 144, gaps
    // of 4, a colour bar of max(8, 192 / 16) = 12 pixels: 3 * 192 + 12 + 3 * 4 = 600 x 144.
    r = run_in(d, "render " + m + " --light 2 --view 3 --compare " + kSynth + " --side-by-side --out s.png");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("PSNR") != std::string::npos);
    REQUIRE(png_rgb8(d / "s.png", w, h));
    CHECK(w == 600);
    CHECK(h == 144);
    CHECK(run_in(d, "render " + m + " --light 2 --view 3 --side-by-side --out s2.png").rc == 1);  // needs --compare
    // export to PNG, and a contact sheet: grid 3 of 12 x 9 thumbnails scaled by 96 / 12 = 8 to
    // 96 x 72, gaps of 2: 3 * 98 + 2 = 296 by 3 * 74 + 2 = 224.
    REQUIRE(run_in(d, "export " + kSynth + " --light 1 --view 2 --out e.png").rc == 0);
    REQUIRE(png_rgb8(d / "e.png", w, h));
    CHECK((w == 12 && h == 9));
    CHECK(run_in(d, "export " + kSynth + " --light 1 --view 2 --channel Y --out y.png").rc == 1);
    r = run_in(d, "export " + m + " --contact-sheet --grid 3 --out sheet.png");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("rows lights 0, 12, 24, columns views 0, 12, 24") != std::string::npos);
    REQUIRE(png_rgb8(d / "sheet.png", w, h));
    CHECK(w == 296);
    CHECK(h == 224);
    // export --all: one EXR per pair plus the index, each image equal to the source's.
    r = run_in(d, "export " + kSynth + " --all --quiet --out folder");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(count_files(d / "folder", ".exr") == 25 * 25);
    CHECK(fs::exists(d / "folder" / "btfz-images.json"));
    const auto src = io::open_source(kSynth);
    const auto back = io::open_source((d / "folder").string());
    REQUIRE(back->width() == 12);
    REQUIRE(back->lights().size() == 25);
    std::vector<float> a(3 * 12 * 9), b(a.size());
    for (auto [l, v] : {std::pair<uint32_t, uint32_t>{0, 0}, {7, 19}, {24, 24}}) {
        src->read_image(l, v, a.data());
        back->read_image(l, v, b.data());
        CHECK(a == b);
    }
    // An existing folder is not overwritten.
    r = run_in(d, "export " + kSynth + " --all --out folder");
    CHECK(r.rc == 2);
    CHECK(r.err.find("already exists") != std::string::npos);
    CHECK(run_in(d, "export " + kSynth + " --all --light 0 --out f2").rc == 1);
    CHECK_FALSE(fs::exists(d / "f2"));
}

TEST_CASE("cli conventions: render's PNG is the EXR tone-mapped to sRGB (decoded independently)") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    if (std::system("command -v python3 >/dev/null 2>&1") != 0) { WARN("skipped: no python3 to decode the PNG"); return; }
    const auto d = scratch("pngvalues");
    const std::string m = small_material(d);
    // A PNG reader of its own (zlib from Python's standard library, the five PNG filters by hand),
    // printing width, height and every byte of the RGB rows.
    std::ofstream(d / "png.py") << R"(import sys, zlib, struct
b = open(sys.argv[1], 'rb').read()
assert b[:8] == b'\x89PNG\r\n\x1a\n'
i, idat = 8, b''
while i < len(b):
    n, = struct.unpack('>I', b[i:i + 4]); t = b[i + 4:i + 8]; c = b[i + 8:i + 8 + n]; i += 12 + n
    if t == b'IHDR': w, h, depth, ctype = struct.unpack('>IIBB', c[:10]); assert depth == 8 and ctype == 2
    elif t == b'IDAT': idat += c
raw = zlib.decompress(idat); stride = 3 * w; prev = bytearray(stride); out = []; p = 0
for y in range(h):
    f = raw[p]; line = bytearray(raw[p + 1:p + 1 + stride]); p += 1 + stride
    for x in range(stride):
        a = line[x - 3] if x >= 3 else 0; up = prev[x]; ul = prev[x - 3] if x >= 3 else 0
        if f == 1: line[x] = (line[x] + a) & 255
        elif f == 2: line[x] = (line[x] + up) & 255
        elif f == 3: line[x] = (line[x] + (a + up) // 2) & 255
        elif f == 4:
            pa, pb, pc = abs(up - ul), abs(a - ul), abs(a + up - 2 * ul)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else up if pb <= pc else ul)) & 255
    out += line; prev = line
print(w, h, ' '.join(map(str, out)))
)";
    REQUIRE(run_in(d, "render " + m + " --light 2 --view 3 --out r.exr").rc == 0);
    const io::ExrImage exr = io::read_exr_rgb((d / "r.exr").string());
    const size_t n = size_t(exr.width) * exr.height;
    for (const double exposure : {1.0, 4.0}) {
        INFO("exposure " << exposure);
        REQUIRE(run_in(d, "render " + m + " --light 2 --view 3 --exposure " + std::to_string(exposure) + " --out r.png").rc == 0);
        const std::string txt = (d / "px.txt").string();
        REQUIRE(std::system(("python3 '" + (d / "png.py").string() + "' '" + (d / "r.png").string() + "' > '" + txt + "'").c_str()) == 0);
        std::ifstream f(txt);
        uint32_t w = 0, h = 0;
        f >> w >> h;
        REQUIRE(w == exr.width);
        REQUIRE(h == exr.height);
        int worst = 0, lit = 0;
        for (size_t t = 0; t < n; ++t)
            for (int c = 0; c < 3; ++c) {
                int got = -1;
                f >> got;
                // sRGB encoding (IEC 61966-2-1) of the exposed, clipped linear value.
                const double v = std::min(1.0, std::max(0.0, double(exr.data[c * n + t]) * exposure));
                const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
                worst = std::max(worst, std::abs(got - int(std::lround(255 * s))));
                lit += got > 0 && got < 255;
            }
        CHECK(worst <= 1);  // float vs double rounding at the half step
        CHECK(lit > 0);     // not all black or all clipped
    }
}

TEST_CASE("cli conventions: every command of the README's usage block runs as written (small sizes)") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("readme");
    const std::string readme = slurp(fs::path(BTFZ_SOURCE_DIR) / "README.md");
    const size_t at = readme.find("## Using it\n\n```sh\n");
    REQUIRE(at != std::string::npos);
    const size_t b = readme.find('\n', at + 12) + 1, e = readme.find("```\n", b + 6);
    REQUIRE(e != std::string::npos);
    std::istringstream block(readme.substr(b + 6, e - b - 6));
    // Cut to seconds: 16 texels instead of 64 (so a 16-latent budget cannot hold even the two
    // dictionaries: 64 there), a short training, small benchmark shapes.
    auto replace_all = [](std::string s, const std::string& from, const std::string& to) {
        for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
        return s;
    };
    const std::pair<const char*, const char*> small[] = {
        {"size=64", "size=16"}, {"--budget-latents 16", "--budget-latents 64"}, {"--dicts 8 --tau 64", "--dicts 2 --tau 64"}, {"--max-points 48", "--max-points 16"},
        {"--max-iterations 3", "--max-iterations 2"}, {"--max-rounds 20", "--max-rounds 2"}};
    // The benchmarks on the native backend only: lavapipe's pipeline set-up takes ~8 s a run, and
    // the Vulkan paths of these benchmarks are run by "cli: devices and bench projection ...".
    const std::map<std::string, std::string> bench_small = {
        {"projection", "--shape 4x4x12x12 --dicts 2 --no-vulkan"},
        {"encode", "--shape 4x4x12x12 --dicts 2 --tau 8 --points 2"},
        {"train", "--shape 4x4x6x6 --dicts 2 --tau 4 --points 2 --no-vulkan"},
        {"sources", "--sizes 8,16"},
        {"decode", "--shape 4x4x12x12 --dicts 2 --size 16 --seconds 0.05 --no-vulkan"},
        {"dfmf", "--size 12 --directions 5 --repeats 1"},
        {"ceiling", "synth:leather,size=12,sampling=small --latents 8 --no-normalize"}};
    size_t ran = 0, skipped = 0;
    for (std::string line; std::getline(block, line);) {
        if (line.rfind("btfz ", 0) != 0) continue;
        const size_t hash = line.find(" #");
        if (hash != std::string::npos) line = line.substr(0, hash);
        for (size_t o = line.find('['); o != std::string::npos; o = line.find('[')) line.erase(o, line.find(']', o) - o + 1);
        for (const auto& [from, to] : small) line = replace_all(line, from, to);
        std::string stdin_from = "/dev/null";
        if (const size_t lt = line.find(" < "); lt != std::string::npos) {
            stdin_from = (d / line.substr(lt + 3)).string();
            while (!stdin_from.empty() && stdin_from.back() == ' ') stdin_from.pop_back();
            line = line.substr(0, lt);
        }
        std::vector<std::string> runs;
        if (line.rfind("btfz bench ", 0) == 0) {
            std::string alts = line.substr(11, line.find(' ', 11) - 11);
            std::stringstream ss(alts);
            for (std::string k; std::getline(ss, k, '|');) {
                INFO(k);
                REQUIRE(bench_small.count(k));
                runs.push_back("bench " + k + " " + bench_small.at(k) + " --json");
            }
        } else if (line.find("material.btf ") != std::string::npos || line.find(" DIR ") != std::string::npos) {
            ++skipped;  // a Bonn file of your own / the published release: paths to fill in
            continue;
        } else {
            runs.push_back(line.substr(5));
        }
        for (const auto& args : runs) {
            const Run r = run_in(d, args, stdin_from);
            INFO("btfz " << args << "\nstdout: " << r.out << "\nstderr: " << r.err);
            CHECK(r.rc == 0);
            if (args.find("--json") != std::string::npos) CHECK(is_json(r.out));
            ++ran;
        }
    }
    CHECK(ran >= 20);
    // material.btf (with an ensemble, with its own joint basis, with the budget's pick), the release DIR
    // for a material and for its dictionaries
    CHECK(skipped == 5);
    for (const char* f : {"ens.btfz", "leather.btfz", "leather16.btfz", "l0v0.exr", "l0v0.png", "any.png", "src.exr", "sheet.png"})
        CHECK(fs::exists(d / f));
    CHECK(fs::exists(d / "leather_images" / "btfz-images.json"));
    uint32_t w = 0, h = 0;
    CHECK(png_rgb8(d / "l0v0.png", w, h));
}

TEST_CASE("cli conventions: render --shape plane seen from above is the flat texture, a sphere is a disc") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("shape");
    const std::string m = small_material(d);  // 12 x 9 texels
    REQUIRE(run_in(d, "render " + m + " --light-dir 0,0 --view-dir 0,0 --cpu --out flat.exr").rc == 0);
    Run r = run_in(d, "render " + m + " --shape plane --light-dir 0,0 --view-dir 0,0 --size 30x30 --cpu --out plane.exr");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    const io::ExrImage flat = io::read_exr_rgb((d / "flat.exr").string()), plane = io::read_exr_rgb((d / "plane.exr").string());
    REQUIRE(plane.width == 30);
    REQUIRE(plane.height == 30);
    // By hand: the camera spans [-1.5, 1.5] on both axes; the plane covers [-1, 1]; texel column
    // floor((x + 1) / 2 * 12), row floor((1 - y) / 2 * 9); local light and view along the normal.
    size_t inside = 0;
    for (uint32_t py = 0; py < 30; ++py)
        for (uint32_t px = 0; px < 30; ++px) {
            const double x = ((px + 0.5) / 30 * 2 - 1) * 1.5, y = (1 - (py + 0.5) / 30 * 2) * 1.5;
            const bool in = std::fabs(x) <= 1 && std::fabs(y) <= 1;
            inside += in;
            const uint32_t tx = std::min(11u, uint32_t((x + 1) / 2 * 12)), ty = std::min(8u, uint32_t((1 - y) / 2 * 9));
            for (int c = 0; c < 3; ++c) {
                const float want = in ? flat.data[c * 108 + ty * 12 + tx] : 0.f;
                CHECK(plane.data[c * 900 + py * 30 + px] == want);
            }
        }
    CHECK(inside == 20 * 20);
    r = run_in(d, "render " + m + " --shape sphere --light-dir 0,0 --view-dir 0,0 --size 30x30 --cpu --out sphere.exr");
    REQUIRE(r.rc == 0);
    const io::ExrImage sph = io::read_exr_rgb((d / "sphere.exr").string());
    size_t disc = 0, lit = 0;
    for (uint32_t py = 0; py < 30; ++py)
        for (uint32_t px = 0; px < 30; ++px) {
            const double x = ((px + 0.5) / 30 * 2 - 1) * 1.5, y = (1 - (py + 0.5) / 30 * 2) * 1.5;
            const float s = std::fabs(sph.data[py * 30 + px]) + std::fabs(sph.data[900 + py * 30 + px]) + std::fabs(sph.data[1800 + py * 30 + px]);
            if (x * x + y * y < 1) {
                ++disc;
                lit += s > 0;
            } else {
                CHECK(s == 0);  // a miss stays black
            }
        }
    CHECK(lit >= disc * 9 / 10);
    // Refusals: unknown shape, --shape with sampled indices or --compare, --size without --shape.
    CHECK(run_in(d, "render " + m + " --shape cube --light-dir 0,0 --view-dir 0,0 --out c.exr").rc == 1);
    CHECK(run_in(d, "render " + m + " --shape sphere --light 0 --view 0 --out c.exr").rc == 1);
    CHECK(run_in(d, "render " + m + " --light-dir 0,0 --view-dir 0,0 --size 8x8 --out c.exr").rc == 1);
    CHECK_FALSE(fs::exists(d / "c.exr"));
}

TEST_CASE("cli conventions: render --shape on the device equals the CPU evaluator") {
    if (!fs::exists(kBtfz)) { WARN("skipped: " << kBtfz << " not built"); return; }
    const auto d = scratch("shapegpu");
    const std::string m = small_material(d);
    const std::string common = "render " + m + " --shape cylinder --light-dir 50,20 --view-dir 35,60 --size 40x30 --quiet";
    REQUIRE(run_in(d, common + " --cpu --out cpu.exr").rc == 0);
    const Run g = run_in(d, common + " --device 0 --out gpu.exr");
    if (g.rc != 0) { WARN("skipped: no Vulkan device 0: " << g.err); return; }
    const io::ExrImage a = io::read_exr_rgb((d / "cpu.exr").string()), b = io::read_exr_rgb((d / "gpu.exr").string());
    REQUIRE(a.data.size() == b.data.size());
    size_t lit = 0;
    for (size_t i = 0; i < a.data.size(); ++i) {
        CHECK(b.data[i] == Approx(a.data[i]).epsilon(1e-3).margin(1e-5));
        lit += a.data[i] != 0;
    }
    CHECK(lit > a.data.size() / 10);  // a real part of the picture, not a few pixels
}
