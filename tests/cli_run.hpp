// Running the btfz program from the tests, written once for every test file that does: the binary
// of this build, a run with stdout and stderr apart (in a folder, stdin from a file, under a
// timeout) or together, and scratch folders named per test file and process.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace btfz_cli {

namespace fs = std::filesystem;

inline const std::string kBtfz = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";

struct Run {
    int rc = -1;
    std::string out;  // stdout (with stderr after it for run_merged)
    std::string err;  // stderr (run_in only)
};

inline std::string slurp(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

inline int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

// `btfz ARGS` in folder `dir` (relative paths and a stray file named '-' land there), stdin from
// `stdin_from`, stdout and stderr apart (--json must keep stdout pure). `timeout` keeps a blocking
// open from hanging the suite (exit 124 then).
inline Run run_in(const fs::path& dir, const std::string& args, const std::string& stdin_from = "/dev/null",
                  int timeout_s = 120) {
    const fs::path o = dir / "stdout.log", e = dir / "stderr.log";
    const std::string cmd = "cd '" + dir.string() + "' && timeout " + std::to_string(timeout_s) + " " + kBtfz + " " + args +
                            " < " + stdin_from + " > '" + o.string() + "' 2> '" + e.string() + "'";
    Run r;
    r.rc = exit_code(std::system(cmd.c_str()));
    r.out = slurp(o);
    r.err = slurp(e);
    fs::remove(o);
    fs::remove(e);
    return r;
}

// `btfz ARGS` with stderr appended to stdout in `out` (or dropped). One log per process and tag:
// ctest runs the test cases of a file in parallel processes.
inline Run run_merged(const std::string& tag, const std::string& args, bool with_stderr = true) {
    const std::string log = (fs::temp_directory_path() / ("btfz_" + tag + "." + std::to_string(::getpid()) + ".log")).string();
    Run r;
    r.rc = exit_code(std::system((kBtfz + " " + args + " > '" + log + "'" + (with_stderr ? " 2>&1" : " 2>/dev/null")).c_str()));
    r.out = slurp(log);
    fs::remove(log);
    return r;
}

// A fresh, empty folder `PREFIXNAME_PID` in the system's temporary folder.
inline fs::path scratch(const std::string& prefix, const std::string& name) {
    const fs::path d = fs::temp_directory_path() / (prefix + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

}  // namespace btfz_cli
