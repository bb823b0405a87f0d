// Atomic file replacement (spec section "Writing"): temporary file in the same folder, flushed,
// then renamed over the target, so readers see the old file or the new one, never a partial one.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace btfz {

// The one atomic writer of btfz (format, io, tools): a temporary `PATH.tmp-PID-N` beside the
// target, written at any offset (or, by libraries that write files by name, through temp_path():
// open it for writing without removing it), flushed to disk (fsync) and renamed over PATH by
// commit(). Destroyed without commit() (or after a failed one) it removes the temporary, so an
// abandoned or failed write never leaves a file at PATH. Every failure is an IoError naming the
// file and what failed.
class AtomicFile {
public:
    explicit AtomicFile(const std::string& path);  // creates the temporary
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    void write_at(uint64_t offset, const uint8_t* data, size_t n);
    void commit();  // flush to disk, close, rename over the target, remove stale temporaries
    const std::string& path() const { return path_; }
    const std::string& temp_path() const { return tmp_; }

private:
    void discard() noexcept;
    std::string path_, tmp_;
    int fd_ = -1;                 // POSIX
    std::FILE* file_ = nullptr;   // elsewhere
    bool done_ = false;
};

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes);  // throws IoError

}  // namespace btfz
