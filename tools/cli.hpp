// Small helpers shared by the btfz subcommands: argument parsing and error reporting.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace btfz::cli {

// Exit codes shared by all subcommands.
enum Exit { kOk = 0, kUsage = 1, kIo = 2, kInvalid = 3, kFailed = 4 };

// Thrown for a bad command line; main() prints it and exits with kUsage.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Parsed command line of a subcommand: positional arguments, `--flag value` options (repeatable)
// and boolean switches. A flag is a switch when it is listed in `switches`.
class Args {
public:
    Args(const std::vector<std::string>& argv, const std::vector<std::string>& switches) {
        for (size_t i = 0; i < argv.size(); ++i) {
            const std::string& a = argv[i];
            if (a.size() > 2 && a[0] == '-' && a[1] == '-') {
                std::string name = a.substr(2), value;
                const size_t eq = name.find('=');
                bool is_switch = false;
                for (const auto& s : switches) is_switch |= (s == name);
                if (eq != std::string::npos) {
                    value = name.substr(eq + 1);
                    name = name.substr(0, eq);
                } else if (!is_switch) {
                    if (i + 1 >= argv.size()) throw UsageError("option --" + name + " needs a value");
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
    bool has(const std::string& n) const { return opts_.count(n) != 0; }
    std::string get(const std::string& n, const std::string& def = "") const {
        auto it = opts_.find(n);
        return it == opts_.end() ? def : it->second.back();
    }
    std::vector<std::string> all(const std::string& n) const {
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
    std::vector<std::string> pos_;
    std::map<std::string, std::vector<std::string>> opts_;
};

// JSON string escaping for the --json outputs.
inline std::string json_escape(const std::string& s) {
    std::string o;
    for (unsigned char c : s) {
        switch (c) {
            case '"': o += "\\\""; break;
            case '\\': o += "\\\\"; break;
            case '\n': o += "\\n"; break;
            case '\r': o += "\\r"; break;
            case '\t': o += "\\t"; break;
            default:
                if (c < 0x20) {
                    char b[8];
                    std::snprintf(b, sizeof b, "\\u%04x", c);
                    o += b;
                } else {
                    o += char(c);
                }
        }
    }
    return o;
}

}  // namespace btfz::cli
