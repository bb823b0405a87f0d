// Output files appear complete or not at all: writers write a temporary next to the target and
// rename it into place on success; on any error (exception) the temporary is removed.
#pragma once

#include <string>

namespace btfz::io {

// btfz::remove_stale_temps (btfz/format.hpp), the format writer's rule; commit() calls it.
void remove_stale_temps(const std::string& final_path);

class AtomicOutput {
public:
    explicit AtomicOutput(std::string final_path);
    ~AtomicOutput();  // removes the temporary unless commit() succeeded
    AtomicOutput(const AtomicOutput&) = delete;
    AtomicOutput& operator=(const AtomicOutput&) = delete;

    const std::string& temp_path() const { return temp_; }
    const std::string& final_path() const { return final_; }
    // Renames the temporary onto the final path (throws std::runtime_error naming both on failure).
    void commit();

private:
    std::string final_, temp_;
    bool done_ = false;
};

}  // namespace btfz::io
