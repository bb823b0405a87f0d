// compress-many (pipeline/compress_many.hpp).
#include "btfz/pipeline/compress_many.hpp"

#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "btfz/atomic_file.hpp"
#include "btfz/format.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/distributed.hpp"
#include "btfz/validate.hpp"

namespace btfz::pipeline {

namespace {

struct Entry {
    std::string source, name, output;
    uint32_t line = 0;
};

struct Row {
    std::string status;  // ok, skipped, failed
    uint64_t bytes = 0;
    double snr = NAN, snr_ch[3] = {NAN, NAN, NAN};  // Y, U, V
    double seconds = 0;
    double psnr = NAN;  // linear-RGB PSNR of the decoded file against its source (btfz compare)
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
    if (out.empty()) throw InputError("the list " + path + " names no source (one per line, # comments)");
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
      << fmt(r.snr_ch[1], "%.17g") << '\t' << fmt(r.snr_ch[2], "%.17g") << '\t' << fmt(r.seconds, "%.17g") << '\t'
      << fmt(r.psnr, "%.17g") << '\t' << m;
    return o.str();
}

double num_or_nan(const std::string& s) { return s.empty() ? NAN : std::strtod(s.c_str(), nullptr); }

Row decode(const std::string& s) {
    std::vector<std::string> f;
    size_t a = 0;
    for (int i = 0; i < 8; ++i) {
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
    r.psnr = num_or_nan(f[7]);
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
        if (v.size() < 11) continue;
        Row r;
        r.status = v[2];
        r.bytes = std::strtoull(v[3].c_str(), nullptr, 10);
        r.snr = num_or_nan(v[4]);
        for (int c = 0; c < 3; ++c) r.snr_ch[c] = num_or_nan(v[5 + c]);
        r.seconds = num_or_nan(v[8]);
        r.psnr = num_or_nan(v[9]);
        r.message = v[10];
        out[v[0]] = r;
    }
    return out;
}

void write_atomic(const std::string& path, const std::string& text) {
    write_file_atomic(path, std::vector<uint8_t>(text.begin(), text.end()));
}

std::string write_summary(const std::string& dir, const std::vector<Entry>& list, const std::vector<Row>& rows,
                   const std::string& ensemble, double seconds, uint64_t psnr_pairs) {
    std::ostringstream c;
    c << "material,output,status,bytes,snr_db,snr_y_db,snr_u_db,snr_v_db,seconds,psnr_db,message\n";
    for (size_t i = 0; i < list.size(); ++i) {
        const Row& r = rows[i];
        if (r.status.empty()) continue;  // not done yet
        c << csv_field(list[i].source) << ',' << csv_field(list[i].name + ".btfz") << ',' << r.status << ',' << r.bytes << ','
          << fmt(r.snr) << ',' << fmt(r.snr_ch[0]) << ',' << fmt(r.snr_ch[1]) << ',' << fmt(r.snr_ch[2]) << ','
          << fmt(r.seconds, "%.3f") << ',' << fmt(r.psnr) << ',' << csv_field(r.message) << '\n';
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
          << ", \"snr_v_db\": " << jn(r.snr_ch[2]) << ", \"seconds\": " << jn(r.seconds) << ", \"psnr_db\": " << jn(r.psnr)
          << ", \"message\": " << json::str(r.message) << "}";
        first = false;
    }
    j << "\n  ],\n  \"compressed\": " << done << ", \"skipped\": " << skipped << ", \"failed\": " << failed
      << ", \"pending\": " << list.size() - done - skipped - failed << ", \"bytes\": " << bytes
      << ", \"seconds\": " << fmt(seconds, "%.3f") << ",\n  \"snr\": \"10 log10(energy / error) of the compress report, normalised space\", \"psnr\": \"linear-RGB PSNR of the decoded file against its source (btfz compare, "
      << psnr_pairs << " random pairs, seed 1; empty where the source has no RGB or 0 pairs)\"\n}\n";
    write_atomic(dir + "/summary.json", j.str());
    return j.str();
}

}  // namespace

ManyReport compress_many(const std::string& list_path, const std::string& dir, const CompressParams& p, const Note& note,
                         uint64_t psnr_pairs) {
    p.validate();
    const pipeline::mpi::World world = pipeline::mpi::world();
    const bool root = world.rank == 0;
    const auto say = [&](const std::string& s) {
        if (note) note(s);
    };
    std::error_code ec;
    if (root) {
        std::filesystem::create_directories(dir, ec);
        if (!std::filesystem::is_directory(dir, ec)) throw IoError("cannot create the output folder " + dir);
        if (!p.ensemble.empty() && !std::filesystem::exists(p.ensemble, ec))
            throw IoError("ensemble " + p.ensemble + ": no such file");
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
                say(list[i].output + ": exists but does not validate; compressing again");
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
    if (root)
        say(std::to_string(list.size()) + " material(s), " + std::to_string(todo.size()) + " to compress, " +
            std::to_string(list.size() - todo.size()) + " skipped" +
            (world.size > 1 ? ", " + std::to_string(world.size - 1) + " worker rank(s)" : std::string()));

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
            if (psnr_pairs > 0) {
                // PSNR where the source can give linear RGB (btfz compare over psnr_pairs random pairs);
                // a source without RGB (coefficients only) leaves it empty.
                try {
                    CompareParams cp;
                    cp.engine.pairs = psnr_pairs;
                    cp.engine.threads = 1;  // ranks share the machine
                    r.psnr = compare(e.source, e.output, cp).result.btfz.psnr_rgb;
                } catch (const std::exception& ex) {
                    r.message = std::string("no PSNR: ") + ex.what();
                }
            }
        } catch (const pipeline::ParamError& ex) {
            r.status = "failed";
            r.message = ex.what();
        } catch (const std::exception& ex) {
            r.status = "failed";
            r.message = ex.what();
        }
        r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        say("[rank " + std::to_string(world.rank) + "] " + e.source + " -> " + e.output + ": " + r.status +
            (r.message.empty() ? std::string() : " (" + r.message + ")"));
        return encode(r);
    };
    const auto done = [&](uint64_t k, const std::string& res) {
        rows[todo[k]] = decode(res);
        write_summary(dir, list, rows, p.ensemble, since(), psnr_pairs);
    };
    pipeline::mpi::work_queue(todo.size(), work, done);
    ManyReport rep;
    rep.root = root;
    rep.materials = list.size();
    if (!root) return rep;
    rep.summary_json = write_summary(dir, list, rows, p.ensemble, since(), psnr_pairs);
    for (const auto& r : rows) rep.failed += r.status == "failed";
    return rep;
}

}  // namespace btfz::pipeline
