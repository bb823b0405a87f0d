// Temp-then-rename output for writers that write by file name (EXR, PNG, streams): a thin name for
// btfz::AtomicFile (btfz/atomic_file.hpp), the one atomic writer, so every output is fsynced.
#include "btfz/io/atomic_file.hpp"

#include "btfz/format.hpp"

namespace btfz::io {

void remove_stale_temps(const std::string& path) { btfz::remove_stale_temps(path); }

AtomicOutput::AtomicOutput(std::string final_path) : final_(std::move(final_path)), file_(final_) {}

AtomicOutput::~AtomicOutput() = default;  // AtomicFile removes the temporary unless committed

void AtomicOutput::commit() { file_.commit(); }

}  // namespace btfz::io
