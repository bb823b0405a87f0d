// The btfz subcommands. Each returns the process exit code (see cli.hpp) and may throw
// cli::UsageError (exit 1) or std::exception (exit 4, message printed).
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace btfz::cli {
class Args;
}
namespace btfz::engine {
class Context;
}

namespace btfz::cmd {
using Argv = std::vector<std::string>;

// What a benchmark compares: the native backend always, plus a Vulkan device unless --no-vulkan or
// --device native (default device 0). bench/src/bench_engine.cpp.
struct BenchTargets {
    std::unique_ptr<engine::Context> vulkan;
    std::string why_no_vulkan;
};
BenchTargets bench_targets(const cli::Args& a);

// tools/cmd_engine.cpp (compress: tools/cmd_compress.cpp, render: tools/cmd_render.cpp)
int devices(const Argv&);
int compress(const Argv&);
int bench(const Argv&);  // dispatches: projection, encode, train, sources, decode, dfmf, ceiling
int render(const Argv&);

// tools/cmd_format.cpp
int info(const Argv&);
int validate(const Argv&);
int plan(const Argv&);

// tools/cmd_io.cpp
int export_image(const Argv&);
int import_sparsebtf(const Argv&);

// tools/cmd_compare.cpp
int compare(const Argv&);

// tools/cmd_train.cpp
int train(const Argv&);
int merge_ensembles(const Argv&);

// tools/cmd_compress_many.cpp
int compress_many(const Argv&);

// The benchmarks, bench/src/: bench_engine.cpp (projection, encode, and the targets they share),
// bench_sources.cpp, bench_decode.cpp, bench_dfmf.cpp, bench_ceiling.cpp, bench_train.cpp.
int bench_projection(const Argv&);
int bench_encode(const Argv&);
int bench_sources(const Argv&);
int bench_decode(const Argv&);
int bench_dfmf(const Argv&);
int bench_ceiling(const Argv&);
int bench_train(const Argv&);
}  // namespace btfz::cmd
