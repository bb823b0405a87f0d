// btfz devices | bench projection|encode (train, sources routed to their owners)
#include <chrono>
#include <cstdio>
#include <string>

#include "btfz/engine/bench.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/kernels.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

Shape parse_shape(const std::string& s) {
    Shape sh;
    if (std::sscanf(s.c_str(), "%ux%ux%ux%u", &sh.m1, &sh.m2, &sh.nL, &sh.nV) != 4 || sh.size() == 0)
        throw cli::UsageError("--shape '" + s + "': expected M1xM2xNLxNV, e.g. 10x10x151x151");
    return sh;
}

std::string device_json(const engine::DeviceInfo& d) {
    return "\"" + cli::json_escape(d.name) + " (" + d.type + ")\"";
}

int bench_projection_cmd(const Argv& argv) {
    cli::Args a(argv, {"json", "help"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "points", "repeats"});
    if (a.has("help")) {
        std::printf("btfz bench projection [--shape 10x10x151x151] [--dicts 8] [--points 1] [--repeats 2]\n"
                    "                      [--device SEL] [--json]\n"
                    "Projection GFLOP/s (2 N (m1+m2+nL+nV) per point and dictionary) beside the engine's\n"
                    "GEMM GFLOP/s on the same device, measured in this run.\n");
        return 0;
    }
    const Shape s = parse_shape(a.get("shape", "10x10x151x151"));
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    const uint32_t P = uint32_t(a.get_int("points", 1));
    const int reps = int(a.get_int("repeats", 2));
    if (K < 1 || K > 255) throw cli::UsageError("--dicts " + std::to_string(K) + " must be 1..255");
    engine::Context ctx(a.get("device"));
    auto k = engine::make_vulkan_kernels(ctx);
    const double gemm = engine::gemm_gflops(ctx);
    const auto pb = engine::bench_projection(*k, s, K, P, reps);
    const double ratio = pb.gflops / gemm;
    if (a.has("json")) {
        std::printf("{\"device\": %s, \"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"points\": %u, "
                    "\"projection_seconds\": %.6f, \"projection_gflops\": %.4f, \"gemm_gflops\": %.4f, "
                    "\"ratio\": %.4f}\n",
                    device_json(ctx.info()).c_str(), s.m1, s.m2, s.nL, s.nV, K, P, pb.seconds, pb.gflops, gemm,
                    ratio);
    } else {
        std::printf("device      %s (%s)\nshape       %ux%ux%ux%u, K = %u, %u point(s)\n", ctx.info().name.c_str(),
                    ctx.info().type.c_str(), s.m1, s.m2, s.nL, s.nV, K, P);
        std::printf("projection  %.3f s  %.2f GFLOP/s\ngemm        %.2f GFLOP/s (best of 256^3, 512^3, 1024^3)\n"
                    "ratio       %.2f\n",
                    pb.seconds, pb.gflops, gemm, ratio);
    }
    return 0;
}

int bench_encode_cmd(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-reference"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "points", "tau", "epsilon", "no-reference"});
    if (a.has("help")) {
        std::printf("btfz bench encode [--shape 10x10x31x31] [--dicts 8] [--points 4] [--tau 64]\n"
                    "                  [--epsilon 1e-5] [--no-reference] [--device SEL] [--json]\n"
                    "Data points encoded per second (projection on all K dictionaries, selection,\n"
                    "membership) on the device and with the CPU reference.\n");
        return 0;
    }
    const Shape s = parse_shape(a.get("shape", "10x10x31x31"));
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    const uint32_t P = uint32_t(a.get_int("points", 4));
    engine::EncodeParams prm;
    prm.tau = uint32_t(a.get_int("tau", 64));
    prm.epsilon = float(a.get_double("epsilon", 1e-5));
    engine::Context ctx(a.get("device"));
    auto k = engine::make_vulkan_kernels(ctx);
    const double gpu = engine::bench_encode(*k, s, K, P, prm, 2);
    double ref = 0;
    if (!a.has("no-reference")) {
        auto r = engine::make_reference_kernels();
        ref = engine::bench_encode(*r, s, K, 1, prm, 1);
    }
    if (a.has("json")) {
        std::printf("{\"device\": %s, \"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"tau\": %u, "
                    "\"points_per_s\": %.4f, \"reference_points_per_s\": %.4f, \"ratio\": %.3f}\n",
                    device_json(ctx.info()).c_str(), s.m1, s.m2, s.nL, s.nV, K, prm.tau, gpu, ref,
                    ref > 0 ? gpu / ref : 0.0);
    } else {
        std::printf("device     %s (%s)\nshape      %ux%ux%ux%u, K = %u, tau = %u\n", ctx.info().name.c_str(),
                    ctx.info().type.c_str(), s.m1, s.m2, s.nL, s.nV, K, prm.tau);
        std::printf("device     %.3f points/s\nreference  %.3f points/s (one core, double accumulation)\n",
                    gpu, ref);
        if (ref > 0) std::printf("ratio      %.2f\n", gpu / ref);
    }
    return 0;
}

}  // namespace

int devices(const Argv& argv) {
    cli::Args a(argv, {"json", "help"});
    a.allow_only({"json", "help"});
    if (a.has("help")) {
        std::printf("btfz devices [--json]\nLists Vulkan devices; choose one with --device or BTFZ_DEVICE "
                    "(index or name substring).\n");
        return 0;
    }
    std::string why;
    const auto list = engine::list_devices(&why);
    if (list.empty()) {
        std::fprintf(stderr, "btfz devices: no Vulkan device: %s\n", why.c_str());
        return cli::kFailed;
    }
    if (a.has("json")) std::printf("[");
    for (size_t i = 0; i < list.size(); ++i) {
        const auto& d = list[i];
        if (a.has("json")) {
            std::printf("%s{\"index\": %u, \"name\": \"%s\", \"type\": \"%s\", \"api\": \"%u.%u\", "
                        "\"heap_bytes\": %llu, \"max_storage_buffer_range\": %llu, \"subgroup_size\": %u, "
                        "\"max_shared_memory\": %u, \"storage_16bit\": %s}",
                        i ? ", " : "", d.index, cli::json_escape(d.name).c_str(), d.type.c_str(),
                        VK_API_VERSION_MAJOR(d.api_version), VK_API_VERSION_MINOR(d.api_version),
                        (unsigned long long)d.heap_bytes, (unsigned long long)d.max_storage_buffer_range,
                        d.subgroup_size, d.max_shared_memory, d.storage_16bit ? "true" : "false");
        } else {
            std::printf("%u: %s (%s, Vulkan %u.%u, %s)\n   heap %.1f GiB, %.0f MiB per storage binding, "
                        "subgroup %u, shared memory %u KiB, 16-bit storage %s\n",
                        d.index, d.name.c_str(), d.type.c_str(), VK_API_VERSION_MAJOR(d.api_version),
                        VK_API_VERSION_MINOR(d.api_version), d.driver.c_str(), d.heap_bytes / 1073741824.0,
                        d.max_storage_buffer_range / 1048576.0, d.subgroup_size, d.max_shared_memory / 1024,
                        d.storage_16bit ? "yes" : "no");
        }
    }
    if (a.has("json")) std::printf("]\n");
    return 0;
}

int bench(const Argv& argv) {
    if (argv.empty() || argv[0] == "--help") {
        std::printf("btfz bench projection|encode|train|sources [options] [--json]\n");
        return argv.empty() ? cli::kUsage : 0;
    }
    const Argv rest(argv.begin() + 1, argv.end());
    if (argv[0] == "projection") return bench_projection_cmd(rest);
    if (argv[0] == "encode") return bench_encode_cmd(rest);
    if (argv[0] == "train") return bench_train(rest);
    if (argv[0] == "sources") return bench_sources(rest);
    throw cli::UsageError("unknown benchmark '" + argv[0] + "' (projection, encode, train, sources)");
}

}  // namespace btfz::cmd
