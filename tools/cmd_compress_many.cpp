// btfz compress-many: every material of a list through pipeline::compress with one ensemble, into
// one folder, with a summary table (summary.csv, summary.json). Under mpirun rank 0 hands the
// materials out one at a time to the ranks as they free up (pipeline::mpi::work_queue); without
// MPI one process does them all. Outputs that already exist and validate are skipped (resume).
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/distributed.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/validate.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "mpi_guard.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz compress-many --list materials.txt --out-dir DIR [--ensemble E.btfz] [--budget-latents N |\n"
    "                   --tau Y,U,V] [--link-ensemble] [--patch AxB] [--tile AxB] [--channels Y,U,V]\n"
    "                   [--device SEL|local-rank|A,B,..] [--reference] [--json] [--quiet]\n"
    "Compresses every source of the list (one per line, as `btfz compress` takes it: a .btf file, an\n"
    "image folder or synth:PRESET,...; blank lines and lines starting with # are skipped) with the same\n"
    "options into DIR/NAME.btfz, NAME from the source's file name (synth: the preset and parameters;\n"
    "a name met twice gets _LINE appended). Writes DIR/summary.csv and DIR/summary.json (material,\n"
    "output, status, bytes, SNR of the compress report in the normalised space, overall and per\n"
    "channel, seconds), rewritten as each material finishes. Outputs that exist and validate are\n"
    "skipped (status skipped; figures kept from the previous summary), so a stopped run resumes.\n"
    "Under mpirun -np N, rank 0 hands out the materials one at a time to ranks 1..N-1 as they free up\n"
    "(N - 1 workers; rank 0 only dispatches and writes the summary). --device local-rank: the Vulkan\n"
    "device of this rank's index on its machine; A,B,..: one selector per local rank.\n"
    "Exit 4 when a material failed.\n";

struct Entry {
    std::string source, name, output;
    uint32_t line = 0;
};

struct Row {
    std::string status;  // ok, skipped, failed
    uint64_t bytes = 0;
    double snr = NAN, snr_ch[3] = {NAN, NAN, NAN};  // Y, U, V
    double seconds = 0;
    std::string message;
};

std::string trim(const std::string& s) {
    const size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
    return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

// Characters safe in a file name; the rest become '_'.
std::string safe_name(const std::string& s) {
    std::string o;
    for (char c : s) o += (std::isalnum((unsigned char)c) || c == '-' || c == '.' || c == '=') ? c : '_';
    return o.empty() ? "material" : o;
}

std::string output_name(const std::string& source) {
    if (source.rfind("synth:", 0) == 0) return safe_name("synth_" + source.substr(6));
    std::filesystem::path p(source);
    while (!p.empty() && p.filename().empty()) p = p.parent_path();  // "dir/" -> "dir"
    return safe_name(p.stem().string());
}

std::vector<Entry> read_list(const std::string& path, const std::string& dir) {
    std::ifstream f(path);
    if (!f) throw IoError("cannot read the list " + path);
    std::vector<Entry> out;
    std::map<std::string, uint32_t> seen;
    std::string line;
    for (uint32_t n = 1; std::getline(f, line); ++n) {
        const std::string s = trim(line);
        if (s.empty() || s[0] == '#') continue;
        Entry e;
        e.source = s;
        e.line = n;
        e.name = output_name(s);
        if (seen.count(e.name)) e.name += "_" + std::to_string(n);
        seen[e.name] = n;
        e.output = dir + "/" + e.name + ".btfz";
        out.push_back(e);
    }
    if (f.bad()) throw IoError("cannot read the list " + path);
    if (out.empty()) throw cli::InputError("the list " + path + " names no source (one per line, # comments)");
    return out;
}

std::string fmt(double v, const char* f = "%.4f") {
    if (!std::isfinite(v)) return "";
    char b[40];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

// A Row through the work queue: tab-separated fields (the message last, tabs removed).
std::string encode(const Row& r) {
    std::string m = r.message;
    for (char& c : m)
        if (c == '\t' || c == '\n') c = ' ';
    std::ostringstream o;
    o << r.status << '\t' << r.bytes << '\t' << fmt(r.snr, "%.17g") << '\t' << fmt(r.snr_ch[0], "%.17g") << '\t'
      << fmt(r.snr_ch[1], "%.17g") << '\t' << fmt(r.snr_ch[2], "%.17g") << '\t' << fmt(r.seconds, "%.17g") << '\t' << m;
    return o.str();
}

double num_or_nan(const std::string& s) { return s.empty() ? NAN : std::strtod(s.c_str(), nullptr); }

Row decode(const std::string& s) {
    std::vector<std::string> f;
    size_t a = 0;
    for (int i = 0; i < 7; ++i) {
        const size_t b = s.find('\t', a);
        if (b == std::string::npos) throw std::runtime_error("compress-many: malformed result from a rank");
        f.push_back(s.substr(a, b - a));
        a = b + 1;
    }
    Row r;
    r.status = f[0];
    r.bytes = std::strtoull(f[1].c_str(), nullptr, 10);
    r.snr = num_or_nan(f[2]);
    for (int c = 0; c < 3; ++c) r.snr_ch[c] = num_or_nan(f[3 + c]);
    r.seconds = num_or_nan(f[6]);
    r.message = s.substr(a);
    return r;
}

std::string csv_field(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string o = "\"";
    for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
    return o + "\"";
}

// The rows of a summary.csv written by this command (material -> row), for skipped outputs.
std::map<std::string, Row> read_summary_csv(const std::string& path) {
    std::map<std::string, Row> out;
    std::ifstream f(path);
    std::string line;
    bool header = true;
    while (std::getline(f, line)) {
        if (header) {
            header = false;
            continue;
        }
        std::vector<std::string> v;
        std::string cur;
        bool q = false;
        for (size_t i = 0; i < line.size(); ++i) {
            const char c = line[i];
            if (q) {
                if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
                else if (c == '"') q = false;
                else cur += c;
            } else if (c == '"') q = true;
            else if (c == ',') v.push_back(cur), cur.clear();
            else cur += c;
        }
        v.push_back(cur);
        if (v.size() < 10) continue;
        Row r;
        r.status = v[2];
        r.bytes = std::strtoull(v[3].c_str(), nullptr, 10);
        r.snr = num_or_nan(v[4]);
        for (int c = 0; c < 3; ++c) r.snr_ch[c] = num_or_nan(v[5 + c]);
        r.seconds = num_or_nan(v[8]);
        r.message = v[9];
        out[v[0]] = r;
    }
    return out;
}

void write_atomic(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp" + std::to_string(::getpid());
    {
        std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
        f << text;
        if (!f.flush()) throw IoError("cannot write " + tmp);
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw IoError("cannot write " + path + ": " + ec.message());
}

std::string write_summary(const std::string& dir, const std::vector<Entry>& list, const std::vector<Row>& rows,
                   const std::string& ensemble, double seconds) {
    std::ostringstream c;
    c << "material,output,status,bytes,snr_db,snr_y_db,snr_u_db,snr_v_db,seconds,message\n";
    for (size_t i = 0; i < list.size(); ++i) {
        const Row& r = rows[i];
        if (r.status.empty()) continue;  // not done yet
        c << csv_field(list[i].source) << ',' << csv_field(list[i].name + ".btfz") << ',' << r.status << ',' << r.bytes << ','
          << fmt(r.snr) << ',' << fmt(r.snr_ch[0]) << ',' << fmt(r.snr_ch[1]) << ',' << fmt(r.snr_ch[2]) << ','
          << fmt(r.seconds, "%.3f") << ',' << csv_field(r.message) << '\n';
    }
    write_atomic(dir + "/summary.csv", c.str());
    const auto jn = [](double v) { return std::isfinite(v) ? fmt(v) : std::string("null"); };
    std::ostringstream j;
    uint64_t done = 0, failed = 0, skipped = 0, bytes = 0;
    j << "{\n  \"ensemble\": " << json::str(ensemble) << ",\n  \"materials\": [";
    bool first = true;
    for (size_t i = 0; i < list.size(); ++i) {
        const Row& r = rows[i];
        if (r.status.empty()) continue;
        done += r.status == "ok";
        failed += r.status == "failed";
        skipped += r.status == "skipped";
        bytes += r.bytes;
        j << (first ? "\n" : ",\n") << "    {\"material\": " << json::str(list[i].source)
          << ", \"output\": " << json::str(list[i].name + ".btfz") << ", \"line\": " << list[i].line
          << ", \"status\": \"" << r.status << "\", \"bytes\": " << r.bytes << ", \"snr_db\": " << jn(r.snr)
          << ", \"snr_y_db\": " << jn(r.snr_ch[0]) << ", \"snr_u_db\": " << jn(r.snr_ch[1])
          << ", \"snr_v_db\": " << jn(r.snr_ch[2]) << ", \"seconds\": " << jn(r.seconds)
          << ", \"message\": " << json::str(r.message) << "}";
        first = false;
    }
    j << "\n  ],\n  \"compressed\": " << done << ", \"skipped\": " << skipped << ", \"failed\": " << failed
      << ", \"pending\": " << list.size() - done - skipped - failed << ", \"bytes\": " << bytes
      << ", \"seconds\": " << fmt(seconds, "%.3f") << ",\n  \"snr\": \"10 log10(energy / error) of the compress report, normalised space\"\n}\n";
    write_atomic(dir + "/summary.json", j.str());
    return j.str();
}

std::array<uint32_t, 2> pair_opt(const cli::Args& a, const char* flag, std::array<uint32_t, 2> dflt, uint32_t max) {
    return a.has(flag) ? pipeline::parse_pair(flag, a.get(flag), max) : dflt;
}

int compress_many_rank(const Argv& argv) {
    cli::Args a(argv, {"help", "json", "quiet", "link-ensemble", "reference"});
    a.allow_only({"help", "json", "quiet", "list", "out-dir", "ensemble", "budget-latents", "tau", "link-ensemble",
                  "patch", "tile", "channels", "device", "reference"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    if (!a.positional().empty()) throw cli::UsageError("unexpected argument '" + a.positional()[0] + "'");
    const std::string list_path = a.need("list"), dir = a.need("out-dir");
    pipeline::CompressParams p;
    p.ensemble = a.get("ensemble");
    p.link_ensemble = a.has("link-ensemble");
    if (a.has("budget-latents")) p.budget_latents = pipeline::parse_number("budget_latents", a.get("budget-latents"));
    if (a.has("tau")) {
        const auto t = pipeline::parse_taus("tau", a.get("tau"), 3);
        p.tau = std::array<uint32_t, 3>{t[0], t[1], t[2]};
    }
    p.patch = pair_opt(a, "patch", p.patch, pipeline::kPatchMax);
    p.tile = pair_opt(a, "tile", p.tile, pipeline::kTileMax);
    p.channels = a.get("channels", "Y,U,V");
    p.device = a.get("device");
    p.reference = a.has("reference");
    p.validate();
    const bool quiet = a.has("quiet"), json_out = a.has("json");

    const pipeline::mpi::World world = pipeline::mpi::world();
    const bool root = world.rank == 0;
    std::error_code ec;
    if (root) {
        std::filesystem::create_directories(dir, ec);
        if (!std::filesystem::is_directory(dir, ec)) throw IoError("cannot create the output folder " + dir);
        if (!p.ensemble.empty() && !std::filesystem::exists(p.ensemble, ec))
            throw IoError("--ensemble " + p.ensemble + ": no such file");
    }
    const std::vector<Entry> list = read_list(list_path, dir);
    const auto t0 = std::chrono::steady_clock::now();
    const auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

    // Resume: outputs that exist and validate are skipped (decided on rank 0, which then hands out
    // only the others). Their figures come from the previous summary when it has them.
    std::vector<Row> rows(list.size());
    std::string todo_text;  // indices to do, rank 0's decision, broadcast
    if (root) {
        const auto previous = read_summary_csv(dir + "/summary.csv");
        for (size_t i = 0; i < list.size(); ++i) {
            if (!std::filesystem::exists(list[i].output, ec)) {
                todo_text += std::to_string(i) + " ";
                continue;
            }
            bool valid = false;
            try {
                valid = validate_file(list[i].output).valid();
            } catch (const std::exception&) {
            }
            if (!valid) {
                if (!quiet) std::fprintf(stderr, "%s: exists but does not validate; compressing again\n", list[i].output.c_str());
                todo_text += std::to_string(i) + " ";
                continue;
            }
            Row r;
            const auto it = previous.find(list[i].source);
            if (it != previous.end() && (it->second.status == "ok" || it->second.status == "skipped")) r = it->second;
            r.status = "skipped";
            r.bytes = std::filesystem::file_size(list[i].output, ec);
            r.message = "valid output exists";
            rows[i] = r;
        }
    }
    pipeline::mpi::broadcast(todo_text);
    std::vector<uint64_t> todo;
    {
        std::istringstream in(todo_text);
        for (uint64_t i; in >> i;) todo.push_back(i);
    }
    if (root && !quiet)
        std::fprintf(stderr, "compress-many: %zu material(s), %zu to compress, %zu skipped%s\n", list.size(), todo.size(),
                     list.size() - todo.size(),
                     world.size > 1 ? (", " + std::to_string(world.size - 1) + " worker rank(s)").c_str() : "");

    const auto work = [&](uint64_t k) {
        const Entry& e = list[todo[k]];
        const auto w0 = std::chrono::steady_clock::now();
        Row r;
        try {
            pipeline::CompressHooks hooks;  // silent: many ranks share one terminal
            pipeline::CompressParams q = p;
            q.device = pipeline::mpi::device_for_rank(p.device);
            const pipeline::CompressReport rep = pipeline::compress(e.source, e.output, q, hooks);
            r.status = "ok";
            r.bytes = rep.bytes;
            r.snr = rep.snr_db;
            for (const auto& c : rep.channels) r.snr_ch[c.name == 'Y' ? 0 : c.name == 'U' ? 1 : 2] = c.snr_db;
        } catch (const pipeline::ParamError& ex) {
            r.status = "failed";
            r.message = ex.cli_message();
        } catch (const std::exception& ex) {
            r.status = "failed";
            r.message = ex.what();
        }
        r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        if (!quiet)
            std::fprintf(stderr, "[rank %d] %s -> %s: %s%s\n", world.rank, e.source.c_str(), e.output.c_str(),
                         r.status.c_str(), r.message.empty() ? "" : (" (" + r.message + ")").c_str());
        return encode(r);
    };
    const auto done = [&](uint64_t k, const std::string& res) {
        rows[todo[k]] = decode(res);
        write_summary(dir, list, rows, p.ensemble, since());
    };
    pipeline::mpi::work_queue(todo.size(), work, done);
    if (!root) return 0;
    const std::string summary = write_summary(dir, list, rows, p.ensemble, since());
    uint64_t failed = 0;
    for (const auto& r : rows) failed += r.status == "failed";
    if (json_out) std::fputs(summary.c_str(), stdout);
    if (!quiet) std::fprintf(stderr, "wrote %s/summary.csv and summary.json\n", dir.c_str());
    if (failed) {
        std::fprintf(stderr, "btfz compress-many: %llu of %zu material(s) failed (see %s/summary.csv)\n",
                     (unsigned long long)failed, list.size(), dir.c_str());
        return cli::kFailed;
    }
    return 0;
}

}  // namespace

int compress_many(const Argv& argv) { return run_as_rank("compress-many", [&] { return compress_many_rank(argv); }); }

}  // namespace btfz::cmd
