// btfz_conformance: generates the suite from cases.txt and checks files against golden outputs.
//   generate CASES OUT_DIR [GOLDEN_DIR]    build every case into OUT_DIR (and write goldens)
//   check CASES FILES_DIR GOLDEN_DIR SPEC  validate every file, compare with the goldens, check
//                                          each case's expected ids and that every issue id of
//                                          the spec's table has a case
//   same CASES FILES_DIR OTHER_DIR         uncompressed cases are byte-identical in both folders
//   tool BTFZ CASES FILES_DIR GOLDEN_DIR   the btfz program prints the goldens with the spec's exit codes
//   decoded-generate FILES_DIR OUT_DIR     decoded-value vectors of the valid materials (decoded.cpp)
//   decoded-check FILES_DIR VECTORS_DIR    the vectors, through the C API and a from-spec decoder
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <utility>
#if !defined(_WIN32)
#include <sys/wait.h>
#endif

#include "btfz/info.hpp"
#include "btfz/validate.hpp"
#include "cases.hpp"

using namespace btfz;
using namespace btfz::conformance;
namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}
void spill(const fs::path& p, const std::string& s) {
    std::ofstream out(p, std::ios::binary);
    out << s;
}

struct Outputs {
    std::string text, json, info_text, info_json;
};
Outputs outputs_of(const fs::path& file) {
    Outputs o;
    const ValidationResult r = validate_file(file.string());
    o.text = validation_text(r, file.filename().string());
    o.json = validation_json(r);
    if (r.valid()) {
        o.info_text = info_text(file.string());
        o.info_json = info_json(file.string());
    }
    return o;
}

int generate(const std::string& cases, const fs::path& out, const std::string& golden) {
    Suite s = parse_cases(cases);
    fs::create_directories(out);
    if (!golden.empty()) fs::create_directories(golden);
    for (Case& c : s.cases) {
        const std::vector<uint8_t> f = build(s, c, out.string());
        const fs::path p = out / (c.name + ".btfz");
        spill(p, std::string(f.begin(), f.end()));
        if (golden.empty()) continue;
        const Outputs o = outputs_of(p);
        spill(fs::path(golden) / (c.name + ".txt"), o.text);
        spill(fs::path(golden) / (c.name + ".json"), o.json);
        if (!o.info_text.empty()) {
            spill(fs::path(golden) / (c.name + ".info.txt"), o.info_text);
            spill(fs::path(golden) / (c.name + ".info.json"), o.info_json);
        }
    }
    std::printf("generated %zu cases into %s\n", s.cases.size(), out.string().c_str());
    return 0;
}

// Issue ids of the table in spec section 10: rows "| 2001 | fatal | ... |".
std::map<int, std::string> spec_ids(const std::string& spec) {
    std::map<int, std::string> ids;
    std::istringstream in(slurp(spec));
    const std::regex row(R"(^\| (\d{4}) \| (fatal|error|warning) \|)");
    for (std::string line; std::getline(in, line);) {
        std::smatch m;
        if (std::regex_search(line, m, row)) ids[std::stoi(m[1])] = m[2];
    }
    return ids;
}

int check(const std::string& cases, const fs::path& files, const fs::path& golden, const std::string& spec) {
    Suite s = parse_cases(cases);
    const std::map<int, std::string> ids = spec_ids(spec);
    int failures = 0;
    auto bad = [&](const Case& c, const std::string& msg) {
        std::printf("FAIL %s: %s\n", c.name.c_str(), msg.c_str());
        ++failures;
    };
    std::set<int> covered;
    for (const Case& c : s.cases) {
        const fs::path p = files / (c.name + ".btfz");
        if (!fs::exists(p)) {
            bad(c, "missing file " + p.string());
            continue;
        }
        const ValidationResult r = validate_file(p.string());
        if (r.valid() != c.valid()) bad(c, std::string("expected ") + (c.valid() ? "valid" : "invalid"));
        for (int id : c.expect) {
            covered.insert(id);
            if (!ids.count(id)) bad(c, "expects id " + std::to_string(id) + ", which the spec does not define");
            bool found = false;
            for (const auto& m : r.messages) {
                found |= m.id == id;
                if (m.id == id && ids.count(id) && ids.at(id) != severity_name(m.severity))
                    bad(c, "id " + std::to_string(id) + " reported as " + severity_name(m.severity) + ", the spec says " + ids.at(id));
            }
            if (!found) bad(c, "id " + std::to_string(id) + " not reported");
        }
        for (const auto& m : r.messages)
            if (!ids.count(m.id)) bad(c, "reported id " + std::to_string(m.id) + " is not in the spec");
        if (c.expect.empty() && !r.messages.empty()) bad(c, "expected no messages");
        const Outputs o = outputs_of(p);
        auto compare = [&](const std::string& suffix, const std::string& got) {
            const fs::path g = golden / (c.name + suffix);
            if (!fs::exists(g)) return bad(c, "missing golden " + g.string());
            if (slurp(g) != got) bad(c, "output differs from " + g.string() + ":\n" + got);
        };
        compare(".txt", o.text);
        compare(".json", o.json);
        if (r.valid()) {
            compare(".info.txt", o.info_text);
            compare(".info.json", o.info_json);
        }
    }
    for (const auto& [id, sev] : ids)
        if (!covered.count(id)) {
            std::printf("FAIL: spec issue %d (%s) has no conformance case\n", id, sev.c_str());
            ++failures;
        }
    std::printf("%zu cases, %zu spec ids covered, %d failures\n", s.cases.size(), covered.size(), failures);
    return failures ? 1 : 0;
}

#if defined(_WIN32)
#define popen _popen
#define pclose _pclose
#endif

// Runs a command, returns its stdout and exit status.
std::pair<std::string, int> run(const std::string& cmd) {
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return {"", -1};
    std::string out;
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
    const int st = pclose(p);
#if defined(_WIN32)
    return {out, st};
#else
    return {out, WIFEXITED(st) ? WEXITSTATUS(st) : -1};
#endif
}

int tool(const std::string& btfz, const std::string& cases, const fs::path& files, const fs::path& golden) {
    Suite s = parse_cases(cases);
    int failures = 0;
    const std::string cd = "cd \"" + files.string() + "\" && \"" + btfz + "\" ";
    auto expect = [&](const std::string& what, const std::pair<std::string, int>& got, int code, const fs::path& g) {
        if (got.second != code) {
            std::printf("FAIL %s: exit %d, expected %d\n", what.c_str(), got.second, code);
            ++failures;
        } else if (!g.empty() && slurp(g) != got.first) {
            std::printf("FAIL %s: output differs from %s\n", what.c_str(), g.string().c_str());
            ++failures;
        }
    };
    for (const Case& c : s.cases) {
        const std::string f = c.name + ".btfz";
        const int code = c.valid() ? 0 : 3;
        expect("validate " + f, run(cd + "validate " + f), code, golden / (c.name + ".txt"));
        expect("validate --json " + f, run(cd + "validate --json " + f), code, golden / (c.name + ".json"));
        if (c.valid()) {
            expect("info " + f, run(cd + "info " + f), 0, golden / (c.name + ".info.txt"));
            expect("info --json " + f, run(cd + "info --json " + f), 0, golden / (c.name + ".info.json"));
        }
    }
    expect("validate (no file)", run(cd + "validate 2>/dev/null"), 1, {});
    expect("validate missing.btfz", run(cd + "validate missing.btfz 2>/dev/null"), 2, {});
    // The storage formula example of spec section 11.3.
    const auto plan = run(cd + "plan --size 400x400 --patch 10x10 --sampling ubo2014 --dicts 8 --tau 885,64,64 --json");
    expect("plan", plan, 0, {});
    if (plan.first.find("\"total_bytes\": 10316896,") == std::string::npos) {
        std::printf("FAIL plan: total_bytes is not 10316896:\n%s", plan.first.c_str());
        ++failures;
    }
    std::printf("%zu cases run through %s, %d failures\n", s.cases.size(), btfz.c_str(), failures);
    return failures ? 1 : 0;
}

int same(const std::string& cases, const fs::path& a, const fs::path& b) {
    Suite s = parse_cases(cases);
    int failures = 0, compared = 0;
    for (Case& c : s.cases) {
        build(s, c, a.string());  // only to learn whether the case has zstd payloads
        // zstd output may change between zstd versions; the spec fixes the decoded content only.
        if (c.compressed) continue;
        ++compared;
        if (slurp(a / (c.name + ".btfz")) != slurp(b / (c.name + ".btfz"))) {
            std::printf("FAIL %s: committed file differs from the regenerated one (run the conformance-regenerate target)\n", c.name.c_str());
            ++failures;
        }
    }
    std::printf("%d uncompressed cases compared, %d differ\n", compared, failures);
    return failures ? 1 : 0;
}
}  // namespace

int decoded_generate(const std::string& files, const std::string& out);
int decoded_check(const std::string& files, const std::string& vectors);

int main(int argc, char** argv) {
    try {
        const std::string cmd = argc > 1 ? argv[1] : "";
        if (cmd == "generate" && (argc == 4 || argc == 5)) return generate(argv[2], argv[3], argc == 5 ? argv[4] : "");
        if (cmd == "check" && argc == 6) return check(argv[2], argv[3], argv[4], argv[5]);
        if (cmd == "same" && argc == 5) return same(argv[2], argv[3], argv[4]);
        if (cmd == "tool" && argc == 6) return tool(argv[2], argv[3], argv[4], argv[5]);
        if (cmd == "decoded-generate" && argc == 4) return decoded_generate(argv[2], argv[3]);
        if (cmd == "decoded-check" && argc == 4) return decoded_check(argv[2], argv[3]);
        std::fprintf(stderr, "usage: btfz_conformance generate CASES OUT [GOLDEN] | check CASES FILES GOLDEN SPEC | same CASES A B | decoded-generate FILES OUT | decoded-check FILES VECTORS\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "btfz_conformance: %s\n", e.what());
        return 2;
    }
}
