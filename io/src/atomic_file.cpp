// Temp-then-rename output, so a failed command never leaves a partial file behind.
#include "btfz/io/atomic_file.hpp"

#include "btfz/format.hpp"

#include <atomic>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <unistd.h>

namespace btfz::io {

void remove_stale_temps(const std::string& path) { btfz::remove_stale_temps(path); }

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
