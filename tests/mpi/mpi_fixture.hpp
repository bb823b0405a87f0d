// Helpers of the MPI tests: the btfz binary, mpirun (BTFZ_MPIEXEC from CMake's FindMPI) with the
// environment a root container needs, and a scratch folder.
#pragma once

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace mpitest {

inline const std::string kBin = std::string(BTFZ_BINARY_DIR) + "/tools/btfz";

inline bool exists(const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
}

inline std::string slurp(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::ostringstream o;
    o << f.rdbuf();
    return o.str();
}

// Why the MPI tests cannot run here ("" when they can).
inline std::string skip_reason() {
    if (!exists(kBin)) return "btfz binary not built (" + kBin + ")";
    const std::string mpirun = BTFZ_MPIEXEC;
    if (mpirun.empty()) return "btfz built without MPI (BTFZ_MPI off)";
    if (!exists(mpirun)) return "mpirun not found (" + mpirun + ")";
    return "";
}

// One thread per rank (the sums do not depend on it, but the ranks share this machine's cores);
// root may run mpirun in containers.
inline void mpi_env() {
    ::setenv("BTFZ_THREADS", "1", 1);
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    ::setenv("OMPI_MCA_rmaps_base_oversubscribe", "1", 1);
}

// Exit status of `cmd` (stdout and stderr into `log` when given).
inline int sh(const std::string& cmd, const std::string& log = "") {
    const std::string full = cmd + (log.empty() ? " >/dev/null 2>&1" : " >" + log + " 2>&1");
    const int r = std::system(full.c_str());
    return WIFEXITED(r) ? WEXITSTATUS(r) : -1;
}

// `btfz ARGS` on np ranks (np = 0: no mpirun at all).
inline std::string cmd(int np, const std::string& args, const std::string& env = "") {
    const std::string pre = env.empty() ? "" : "env " + env + " ";
    if (np == 0) return pre + kBin + " " + args;
    return pre + std::string(BTFZ_MPIEXEC) + " --oversubscribe -np " + std::to_string(np) + " " + kBin + " " + args;
}

struct Dir {
    std::string path;
    explicit Dir(const std::string& name)
        : path(std::string(BTFZ_BINARY_DIR) + "/test_mpi_" + name + "_" + std::to_string(::getpid())) {
        std::system(("rm -rf " + path + " && mkdir -p " + path).c_str());
    }
    ~Dir() { std::system(("rm -rf " + path).c_str()); }
    std::string operator/(const std::string& f) const { return path + "/" + f; }
};

}  // namespace mpitest
