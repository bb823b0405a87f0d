// Output files appear complete or not at all: writers write a temporary next to the target and
// rename it into place on success; on any error (exception) the temporary is removed.
#pragma once

#include <string>

#include "btfz/atomic_file.hpp"

namespace btfz::io {

// btfz::remove_stale_temps (btfz/format.hpp), the format writer's rule; commit() calls it.
void remove_stale_temps(const std::string& final_path);

class AtomicOutput {
public:
    explicit AtomicOutput(std::string final_path);
    ~AtomicOutput();  // removes the temporary unless commit() succeeded
    AtomicOutput(const AtomicOutput&) = delete;
    AtomicOutput& operator=(const AtomicOutput&) = delete;

    const std::string& temp_path() const { return file_.temp_path(); }
    const std::string& final_path() const { return final_; }
    // Flushes the temporary to disk and renames it onto the final path (IoError naming both on failure).
    void commit();

private:
    std::string final_;
    btfz::AtomicFile file_;  // temporary, fsync and rename: btfz/atomic_file.hpp
};

}  // namespace btfz::io
