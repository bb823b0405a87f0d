// Small helpers shared by the btfz subcommands: argument parsing and error reporting.
#pragma once

#include <sys/stat.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "btfz/json_text.hpp"

namespace btfz::cli {

// Exit codes shared by all subcommands: the same refusal exits the same from every command (the
// README's "Exit codes" table is this one).
//   0 kOk       done
//   1 kUsage    bad command line: unknown option, missing or malformed value, conflicting options,
//               --out naming one of the inputs
//   2 kIo       an input cannot be read or an output cannot be written: missing file, not a regular
//               file (FIFO, device, folder), permission
//   3 kInvalid  the input is readable but invalid or unsuitable for the request: a corrupt .btfz, a
//               material holding only some of Y, U, V where RGB is asked, a source of another size
//   4 kFailed   anything else that went wrong while working
// main() maps the exceptions: UsageError -> 1, btfz::IoError -> 2, btfz::FormatError and InputError
// -> 3, any other std::exception -> 4.
enum Exit { kOk = 0, kUsage = 1, kIo = 2, kInvalid = 3, kFailed = 4 };

// Thrown for a bad command line; main() prints it and exits with kUsage.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Thrown when a readable input does not suit the request (exit kInvalid).
struct InputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Parsed command line of a subcommand: positional arguments, `--flag value` options (repeatable)
// and boolean switches. A flag is a switch when it is listed in `switches`. A lone `-` is a
// positional (stdin); `--` ends the options. Problems found while parsing (an option at the end
// without its value, a single-dash word such as `-q`) are reported by allow_only() after the
// unknown-option check, so `--bogus` says "unknown option" whether or not a value follows it.
class Args {
public:
    Args(const std::vector<std::string>& argv, const std::vector<std::string>& switches) {
        bool options_done = false;
        for (size_t i = 0; i < argv.size(); ++i) {
            const std::string& a = argv[i];
            if (!options_done && a == "--") {
                options_done = true;
            } else if (!options_done && a.size() > 1 && a[0] == '-' && a[1] != '-' && !looks_numeric(a)) {
                singles_.push_back(a);
            } else if (!options_done && a.size() > 2 && a[0] == '-' && a[1] == '-') {
                std::string name = a.substr(2), value;
                const size_t eq = name.find('=');
                bool is_switch = false;
                for (const auto& s : switches) is_switch |= (s == name);
                if (eq != std::string::npos) {
                    value = name.substr(eq + 1);
                    name = name.substr(0, eq);
                } else if (!is_switch) {
                    if (i + 1 >= argv.size()) {
                        novalue_.insert(name);
                        continue;
                    }
                    value = argv[++i];
                } else {
                    value = "1";
                }
                opts_[name].push_back(value);
            } else {
                pos_.push_back(a);
            }
        }
    }
    const std::vector<std::string>& positional() const { return pos_; }
    bool has(const std::string& n) const {
        if (novalue_.count(n)) throw UsageError("option --" + n + " needs a value");
        return opts_.count(n) != 0;
    }
    std::string get(const std::string& n, const std::string& def = "") const {
        has(n);
        auto it = opts_.find(n);
        return it == opts_.end() ? def : it->second.back();
    }
    std::vector<std::string> all(const std::string& n) const {
        has(n);
        auto it = opts_.find(n);
        return it == opts_.end() ? std::vector<std::string>{} : it->second;
    }
    std::string need(const std::string& n) const {
        if (!has(n)) throw UsageError("missing required option --" + n);
        return get(n);
    }
    long long get_int(const std::string& n, long long def) const {
        if (!has(n)) return def;
        return parse_int(n, get(n));
    }
    double get_double(const std::string& n, double def) const {
        if (!has(n)) return def;
        return parse_double(n, get(n));
    }
    // Rejects options the subcommand does not know (typos must not be silently ignored).
    void allow_only(const std::vector<std::string>& known) const {
        for (const auto& kv : opts_) {
            bool ok = false;
            for (const auto& k : known) ok |= (k == kv.first);
            if (!ok) throw UsageError("unknown option --" + kv.first);
        }
        for (const auto& n : novalue_) {
            bool ok = false;
            for (const auto& k : known) ok |= (k == n);
            if (!ok) throw UsageError("unknown option --" + n);
        }
        if (!singles_.empty())
            throw UsageError("unknown option " + singles_[0] + (singles_[0] == "-h" ? "" : " (options are spelt --NAME)"));
        if (!novalue_.empty()) throw UsageError("option --" + *novalue_.begin() + " needs a value");
    }
    static long long parse_int(const std::string& what, const std::string& s) {
        char* end = nullptr;
        errno = 0;
        const long long v = std::strtoll(s.c_str(), &end, 10);
        if (s.empty() || *end != '\0' || errno != 0)
            throw UsageError("--" + what + ": '" + s + "' is not an integer");
        return v;
    }
    static double parse_double(const std::string& what, const std::string& s) {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || *end != '\0') throw UsageError("--" + what + ": '" + s + "' is not a number");
        return v;
    }

private:
    // "-5", "-0.25", "-1,2": values that begin with a minus sign are not options.
    static bool looks_numeric(const std::string& a) { return a.size() > 1 && (std::isdigit((unsigned char)a[1]) || a[1] == '.'); }

    std::vector<std::string> pos_, singles_;
    std::map<std::string, std::vector<std::string>> opts_;
    std::set<std::string> novalue_;
};

// `-` as an input means stdin.
inline bool is_stdin(const std::string& path) { return path == "-"; }

// Reads all of stdin (for `info -` and `validate -`; the format library then reads from memory), at
// most `limit` bytes: `cat /dev/zero | btfz info -` must not grow without bound.
constexpr uint64_t kStdinLimit = uint64_t(1) << 30;
inline std::vector<uint8_t> read_stdin(uint64_t limit = kStdinLimit) {
    std::vector<uint8_t> b;
    char buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, stdin)) > 0) {
        if (b.size() + n > limit)
            throw UsageError("stdin holds more than " + std::to_string(limit >> 20) + " MiB; give the file by name");
        b.insert(b.end(), buf, buf + n);
    }
    if (std::ferror(stdin)) throw std::runtime_error("cannot read stdin");
    return b;
}

// Empty when `path` names a regular file; else why not ("no such file", "not a regular file (a
// FIFO)"). stat() never blocks, where opening a FIFO waits for a writer forever.
inline std::string not_regular_file(const std::string& path) {
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) return std::string("cannot open ") + path + ": " + std::strerror(errno);
    if (S_ISREG(st.st_mode)) return "";
    const char* what = S_ISFIFO(st.st_mode) ? "a FIFO" : S_ISDIR(st.st_mode) ? "a folder" : S_ISCHR(st.st_mode) ? "a character device"
                       : S_ISBLK(st.st_mode) ? "a block device" : S_ISSOCK(st.st_mode) ? "a socket" : "not a plain file";
    return "cannot read " + path + ": not a regular file (" + what + ")";
}

// For a source argument (a Bonn .btf, a .btfz, an image folder or synth:...): empty when it may be
// opened; else why not. A folder is fine (image folders); a FIFO or device is refused at once.
inline std::string unreadable_source(const std::string& spec) {
    if (spec.rfind("synth:", 0) == 0) return "";
    struct stat st;
    if (::stat(spec.c_str(), &st) != 0) return std::string("cannot open ") + spec + ": " + std::strerror(errno);
    if (S_ISDIR(st.st_mode)) return "";
    return not_regular_file(spec);
}

// True when a and b name the same file (same inode where both exist, same normalised path where
// one does not yet).
inline bool same_file(const std::string& a, const std::string& b) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::exists(a, ec) && fs::exists(b, ec)) {
        const bool eq = fs::equivalent(a, b, ec);
        if (!ec) return eq;
    }
    const fs::path pa = fs::weakly_canonical(a, ec), pb = fs::weakly_canonical(b, ec);
    return pa == pb;
}

// Refuses an output that would replace one of the inputs (the work would read what it destroys),
// and `--out -` where the command writes a file, never a stream: a file named '-' helps nobody.
// Inputs that are not plain paths (synth:..., '-') are skipped.
inline void check_out(const std::string& out, const std::vector<std::string>& inputs, const char* what = "--out") {
    if (out == "-")
        throw UsageError(std::string(what) + " -: this command writes a file, not stdout; give a file name");
    if (out.empty()) throw UsageError(std::string(what) + " needs a file name");
    for (const auto& in : inputs) {
        if (in.empty() || in == "-" || in.rfind("synth:", 0) == 0) continue;
        if (same_file(out, in))
            throw UsageError(std::string(what) + " " + out + " is also an input (" + in + "); refusing to overwrite it");
    }
}

// JSON string escaping for the --json outputs (btfz/json_text.hpp).
inline std::string json_escape(const std::string& s) { return json::escape(s); }

}  // namespace btfz::cli
