// Temp-then-rename output, so a failed command never leaves a partial file behind.
#include "btfz/io/atomic_file.hpp"

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <signal.h>
#include <unistd.h>

namespace btfz::io {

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

AtomicOutput::AtomicOutput(std::string final_path) : final_(std::move(final_path)) {
    static std::atomic<unsigned> counter{0};
    // Same folder as the target so the rename stays on one file system (atomic).
    temp_ = final_ + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
}

AtomicOutput::~AtomicOutput() {
    if (!done_) {
        std::error_code ec;
        std::filesystem::remove(temp_, ec);
    }
}

void AtomicOutput::commit() {
    std::error_code ec;
    std::filesystem::rename(temp_, final_, ec);
    if (ec) throw std::runtime_error(final_ + ": cannot move the finished file into place (" + ec.message() + ")");
    done_ = true;
    remove_stale_temps(final_);
}

}  // namespace btfz::io
