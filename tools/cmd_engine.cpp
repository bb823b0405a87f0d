// btfz devices, and the dispatch of btfz bench to the benchmarks in bench/src/.
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <string>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/bench.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/pipeline/params.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {


int devices(const Argv& argv) {
    cli::Args a(argv, {"json", "help"});
    a.allow_only({"json", "help"});
    if (a.has("help")) {
        std::printf("btfz devices [--json]\nLists the compute backends: the native CPU backend (with its measured BLAS\n"
                    "sgemm rate) and the Vulkan devices. Choose one with --device or BTFZ_DEVICE: 'native', a\n"
                    "Vulkan index or a name substring. Default: the first Vulkan GPU, else the native backend\n"
                    "(a CPU rasteriser such as lavapipe runs the same work far slower than BLAS).\n");
        return 0;
    }
    std::string why;
    const auto list = engine::list_devices(&why);
    unsetenv("BTFZ_DEVICE");  // the automatic choice, whatever the environment says
    const engine::Backend automatic;
    const uint32_t threads = engine::native_threads();
    const double gemm = engine::native_gemm_gflops(threads);
    const bool json = a.has("json");
    const char* def_native = automatic.is_native() ? "true" : "false";
    if (json)
        std::printf("[{\"selector\": \"native\", \"name\": \"%s\", \"type\": \"native\", \"threads\": %u, "
                    "\"gemm_gflops\": %.2f, \"default\": %s}",
                    cli::json_escape(engine::native_description(threads)).c_str(), threads, gemm, def_native);
    else
        std::printf("native: %s%s\n   BLAS sgemm %.1f GFLOP/s measured now\n", engine::native_description(threads).c_str(),
                    automatic.is_native() ? "  [default]" : "", gemm);
    for (size_t i = 0; i < list.size(); ++i) {
        const auto& d = list[i];
        const bool is_def = automatic.vulkan() && automatic.vulkan()->info().index == d.index;
        if (json) {
            std::printf(", {\"selector\": \"%u\", \"index\": %u, \"name\": \"%s\", \"type\": \"%s\", \"api\": \"%u.%u\", "
                        "\"heap_bytes\": %llu, \"max_storage_buffer_range\": %llu, \"subgroup_size\": %u, "
                        "\"max_shared_memory\": %u, \"storage_16bit\": %s, \"default\": %s}",
                        d.index, d.index, cli::json_escape(d.name).c_str(), d.type.c_str(),
                        VK_API_VERSION_MAJOR(d.api_version), VK_API_VERSION_MINOR(d.api_version),
                        (unsigned long long)d.heap_bytes, (unsigned long long)d.max_storage_buffer_range,
                        d.subgroup_size, d.max_shared_memory, d.storage_16bit ? "true" : "false",
                        is_def ? "true" : "false");
        } else {
            std::printf("%u: %s (%s, Vulkan %u.%u, %s)%s\n   heap %.1f GiB, %.0f MiB per storage binding, "
                        "subgroup %u, shared memory %u KiB, 16-bit storage %s\n",
                        d.index, d.name.c_str(), d.type.c_str(), VK_API_VERSION_MAJOR(d.api_version),
                        VK_API_VERSION_MINOR(d.api_version), d.driver.c_str(), is_def ? "  [default]" : "",
                        d.heap_bytes / 1073741824.0, d.max_storage_buffer_range / 1048576.0, d.subgroup_size,
                        d.max_shared_memory / 1024, d.storage_16bit ? "yes" : "no");
        }
    }
    if (json) std::printf("]\n");
    else {
        if (list.empty()) std::printf("(no Vulkan device: %s)\n", why.c_str());
        std::printf("default: %s\n", automatic.reason().c_str());
        std::printf("joint angular dictionaries (--joint-rank, spec 6.9): compress and training on either backend\n");
    }
    return 0;
}

int bench(const Argv& argv) {
    if (argv.empty() || argv[0] == "--help") {
        std::printf("btfz bench projection|encode|train|sources|decode|dfmf|ceiling [options] [--json]\n"
                    "btfz bench NAME --help shows a benchmark's options.\n");
        return argv.empty() ? cli::kUsage : 0;
    }
    const Argv rest(argv.begin() + 1, argv.end());
    if (argv[0] == "projection") return bench_projection(rest);
    if (argv[0] == "encode") return bench_encode(rest);
    if (argv[0] == "train") return bench_train(rest);
    if (argv[0] == "sources") return bench_sources(rest);
    if (argv[0] == "decode") return bench_decode(rest);
    if (argv[0] == "dfmf") return bench_dfmf(rest);
    if (argv[0] == "ceiling") return bench_ceiling(rest);
    throw cli::UsageError("unknown benchmark '" + argv[0] + "' (projection, encode, train, sources, decode, dfmf, ceiling)");
}

}  // namespace btfz::cmd
