// Atomic write: temp file + fsync + rename (POSIX rename replaces atomically; std::rename elsewhere).
#include "atomic_file.hpp"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "btfz/format.hpp"

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#define BTFZ_POSIX_IO 1
#endif

namespace btfz {

#ifdef BTFZ_POSIX_IO
// Temporaries `NAME.tmp-PID-N` left by a writer that was killed (issue 11, defect 4) are removed after
// the next successful write of NAME: only those whose PID is not a live process here and that have
// not been modified for a minute (a writer on another machine sharing the folder keeps touching its
// file; a PID reused by an unrelated process only keeps the file longer). Best effort, never throws.
void remove_stale_temps(const std::string& path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path p(path);
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    const std::string prefix = p.filename().string() + ".tmp-";
    const auto now = fs::file_time_type::clock::now();
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.compare(0, prefix.size(), prefix) != 0) continue;
        const std::string rest = name.substr(prefix.size());
        const size_t dash = rest.find('-');
        if (dash == 0 || dash == std::string::npos || dash + 1 == rest.size()) continue;
        if (rest.find_first_not_of("0123456789-") != std::string::npos || rest.find('-', dash + 1) != std::string::npos) continue;
        const long pid = std::strtol(rest.substr(0, dash).c_str(), nullptr, 10);
        if (pid <= 0 || pid == long(::getpid())) continue;
        if (::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
        std::error_code e2;
        const auto t = fs::last_write_time(it->path(), e2);
        if (e2 || now - t < std::chrono::seconds(60)) continue;
        if (!fs::is_regular_file(it->path(), e2)) continue;
        fs::remove(it->path(), e2);
    }
}
#else
void remove_stale_temps(const std::string&) {}
#endif

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
    static std::atomic<unsigned> counter{0};
#ifdef BTFZ_POSIX_IO
    // A name taken already (a temporary left by an earlier process with this PID) moves on to the next.
    std::string tmp;
    int fd = -1;
    for (int tries = 0; fd < 0 && tries < 100; ++tries) {
        tmp = path + ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter++);
        fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) throw IoError("cannot create " + tmp + ": " + std::strerror(errno));
    size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const std::string why = std::strerror(errno);
            ::close(fd);
            ::unlink(tmp.c_str());
            throw IoError("cannot write " + tmp + ": " + why);
        }
        done += size_t(n);
    }
    if (::fsync(fd) != 0 || ::close(fd) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        throw IoError("cannot flush " + tmp + ": " + why);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        throw IoError("cannot rename " + tmp + " to " + path + ": " + why);
    }
    remove_stale_temps(path);
#else
    const std::string tmp = path + ".tmp-" + std::to_string(counter++);
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw IoError("cannot create " + tmp);
    const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    if (std::fclose(f) != 0 || !ok) {
        std::remove(tmp.c_str());
        throw IoError("cannot write " + tmp);
    }
    std::remove(path.c_str());  // Windows rename does not replace
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        std::remove(tmp.c_str());
        throw IoError("cannot rename " + tmp + " to " + path);
    }
#endif
}

}  // namespace btfz
