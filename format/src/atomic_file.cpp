// Atomic write: temp file + fsync + rename (POSIX rename replaces atomically; std::rename elsewhere).
#include "btfz/atomic_file.hpp"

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

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
    static std::atomic<unsigned> counter{0};
#ifdef BTFZ_POSIX_IO
    // A name taken already (a temporary left by an earlier process with this PID) moves on to the next.
    for (int tries = 0; fd_ < 0 && tries < 100; ++tries) {
        tmp_ = path + ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter++);
        fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
        if (fd_ < 0 && errno != EEXIST) break;
    }
    if (fd_ < 0) throw IoError("cannot create " + tmp_ + ": " + std::strerror(errno));
#else
    tmp_ = path + ".tmp-" + std::to_string(counter++);
    file_ = std::fopen(tmp_.c_str(), "wb");
    if (!file_) throw IoError("cannot create " + tmp_);
#endif
}

AtomicFile::~AtomicFile() {
    if (!done_) discard();
}

void AtomicFile::discard() noexcept {
#ifdef BTFZ_POSIX_IO
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
#else
    if (file_) std::fclose(file_);
    file_ = nullptr;
#endif
    std::remove(tmp_.c_str());
    done_ = true;
}

void AtomicFile::write_at(uint64_t offset, const uint8_t* data, size_t n) {
    if (done_) throw IoError("cannot write " + tmp_ + ": the file is closed already");
#ifdef BTFZ_POSIX_IO
    size_t written = 0;
    while (written < n) {
        const ssize_t k = ::pwrite(fd_, data + written, n - written, off_t(offset + written));
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) {
            const std::string why = k < 0 ? std::strerror(errno) : "no space written";
            discard();
            throw IoError("cannot write " + tmp_ + " at offset " + std::to_string(offset + written) + ": " + why);
        }
        written += size_t(k);
    }
#else
    if (std::fseek(file_, long(offset), SEEK_SET) != 0 || std::fwrite(data, 1, n, file_) != n) {
        discard();
        throw IoError("cannot write " + tmp_ + " at offset " + std::to_string(offset));
    }
#endif
}

void AtomicFile::commit() {
    if (done_) throw IoError("cannot commit " + tmp_ + ": the file is closed already");
#ifdef BTFZ_POSIX_IO
    const int fd = fd_;
    fd_ = -1;
    const bool synced = ::fsync(fd) == 0;
    std::string why = synced ? "" : std::strerror(errno);
    if (::close(fd) != 0 && synced) why = std::strerror(errno);
    if (!why.empty()) {
        discard();
        throw IoError("cannot flush " + tmp_ + ": " + why);
    }
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
        why = std::strerror(errno);
        discard();
        throw IoError("cannot rename " + tmp_ + " to " + path_ + ": " + why);
    }
    done_ = true;
    remove_stale_temps(path_);
#else
    std::FILE* f = file_;
    file_ = nullptr;
    if (std::fclose(f) != 0) {
        discard();
        throw IoError("cannot write " + tmp_);
    }
    std::remove(path_.c_str());  // Windows rename does not replace
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
        discard();
        throw IoError("cannot rename " + tmp_ + " to " + path_);
    }
    done_ = true;
#endif
}

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
    AtomicFile f(path);
    if (!bytes.empty()) f.write_at(0, bytes.data(), bytes.size());
    f.commit();
}

}  // namespace btfz
