// btfz devices | bench projection|encode (train, sources routed to their owners)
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

namespace {

Shape parse_shape(const std::string& s) { return pipeline::parse_shape("shape", s); }

}  // namespace

BenchTargets bench_targets(const cli::Args& a) {
    BenchTargets t;
    const std::string sel = a.get("device");
    if (a.has("no-vulkan") || engine::is_native_selector(sel)) return t;
    try {
        t.vulkan = std::make_unique<engine::Context>(sel.empty() ? "0" : sel);
    } catch (const engine::VulkanError& e) {
        if (!sel.empty()) throw;  // a device the user named must exist
        t.why_no_vulkan = e.what();
        std::fprintf(stderr, "no Vulkan device (%s): native backend only\n", e.what());
    }
    return t;
}

namespace {

int bench_projection_cmd(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-vulkan"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "points", "repeats", "no-vulkan"});
    if (a.has("help")) {
        std::printf("btfz bench projection [--shape 10x10x151x151] [--dicts 8] [--points 1] [--repeats 2]\n"
                    "                      [--device SEL] [--no-vulkan] [--json]\n"
                    "Projection GFLOP/s (2 N (m1+m2+nL+nV) per point and dictionary) beside each backend's\n"
                    "matrix-product ceiling, measured in this run: the native CPU backend (BLAS sgemm on all\n"
                    "threads) and a Vulkan device (the engine's GEMM shaders; --device SEL, default device 0;\n"
                    "--no-vulkan or --device native skips it).\n");
        return 0;
    }
    const Shape s = parse_shape(a.get("shape", "10x10x151x151"));
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    const uint32_t P = uint32_t(a.get_int("points", 1));
    const int reps = int(a.get_int("repeats", 2));
    pipeline::check_K("dicts", uint64_t(std::max<long long>(K, 0)));
    BenchTargets t = bench_targets(a);
    struct Row {
        std::string device;
        engine::ProjectionBench pb;
        double gemm = 0;
    };
    std::vector<Row> rows;
    {
        auto k = engine::make_native_kernels();
        Row r{engine::native_description(), {}, engine::native_gemm_gflops()};
        r.pb = engine::bench_projection(*k, s, K, P, reps);
        rows.push_back(r);
    }
    if (t.vulkan) {
        auto k = engine::make_vulkan_kernels(*t.vulkan);
        Row r{t.vulkan->info().name + " (" + t.vulkan->info().type + ", Vulkan)", {}, engine::gemm_gflops(*t.vulkan)};
        r.pb = engine::bench_projection(*k, s, K, P, reps);
        rows.push_back(r);
    }
    if (a.has("json")) {
        std::printf("{\"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"points\": %u", s.m1, s.m2, s.nL, s.nV, K, P);
        for (size_t i = 0; i < rows.size(); ++i)
            std::printf(", \"%s\": {\"device\": \"%s\", \"projection_seconds\": %.6f, \"projection_gflops\": %.4f, "
                        "\"gemm_gflops\": %.4f, \"ratio\": %.4f}",
                        i ? "vulkan" : "native", cli::json_escape(rows[i].device).c_str(), rows[i].pb.seconds,
                        rows[i].pb.gflops, rows[i].gemm, rows[i].pb.gflops / rows[i].gemm);
        if (rows.size() > 1) std::printf(", \"native_over_vulkan\": %.3f", rows[0].pb.gflops / rows[1].pb.gflops);
        std::printf("}\n");
    } else {
        std::printf("shape       %ux%ux%ux%u, K = %u, %u point(s)\n", s.m1, s.m2, s.nL, s.nV, K, P);
        for (const Row& r : rows)
            std::printf("%s\n  projection  %.4f s  %.2f GFLOP/s\n  ceiling     %.2f GFLOP/s\n  ratio       %.2f\n",
                        r.device.c_str(), r.pb.seconds, r.pb.gflops, r.gemm, r.pb.gflops / r.gemm);
        if (rows.size() > 1) std::printf("native / vulkan projection: %.1fx\n", rows[0].pb.gflops / rows[1].pb.gflops);
    }
    return 0;
}

int bench_encode_cmd(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-reference", "no-vulkan"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "points", "tau", "epsilon", "no-reference", "no-vulkan"});
    if (a.has("help")) {
        std::printf("btfz bench encode [--shape 10x10x31x31] [--dicts 8] [--points 4] [--tau 64]\n"
                    "                  [--epsilon 1e-5] [--no-reference] [--device SEL] [--no-vulkan] [--json]\n"
                    "Data points encoded per second (projection on all K dictionaries, selection,\n"
                    "membership) on the native CPU backend, a Vulkan device (--device SEL, default 0) and\n"
                    "the plain CPU reference, in this run.\n");
        return 0;
    }
    const Shape s = parse_shape(a.get("shape", "10x10x31x31"));
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    const uint32_t P = uint32_t(a.get_int("points", 4));
    engine::EncodeParams prm;
    prm.tau = uint32_t(a.get_int("tau", 64));
    prm.epsilon = float(a.get_double("epsilon", 1e-5));
    BenchTargets t = bench_targets(a);
    auto nk = engine::make_native_kernels();
    const double nat = engine::bench_encode(*nk, s, K, std::max<uint32_t>(P, engine::native_threads()), prm, 2);
    double gpu = 0, ref = 0;
    if (t.vulkan) {
        auto k = engine::make_vulkan_kernels(*t.vulkan);
        gpu = engine::bench_encode(*k, s, K, P, prm, 2);
    }
    if (!a.has("no-reference")) {
        auto r = engine::make_reference_kernels();
        ref = engine::bench_encode(*r, s, K, 1, prm, 1);
    }
    const std::string vname = t.vulkan ? t.vulkan->info().name + " (" + t.vulkan->info().type + ")" : "";
    if (a.has("json")) {
        std::printf("{\"device\": \"%s\", \"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"tau\": %u, "
                    "\"points_per_s\": %.4f, \"vulkan_device\": \"%s\", \"vulkan_points_per_s\": %.4f, "
                    "\"reference_points_per_s\": %.4f, \"native_over_vulkan\": %.3f, \"native_over_reference\": %.3f}\n",
                    cli::json_escape(engine::native_description()).c_str(), s.m1, s.m2, s.nL, s.nV, K, prm.tau, nat,
                    cli::json_escape(vname).c_str(), gpu, ref, gpu > 0 ? nat / gpu : 0.0, ref > 0 ? nat / ref : 0.0);
    } else {
        std::printf("shape      %ux%ux%ux%u, K = %u, tau = %u\n", s.m1, s.m2, s.nL, s.nV, K, prm.tau);
        std::printf("native     %.3f points/s  %s\n", nat, engine::native_description().c_str());
        if (t.vulkan) std::printf("vulkan     %.3f points/s  %s\n", gpu, vname.c_str());
        if (ref > 0) std::printf("reference  %.3f points/s (one core, double accumulation)\n", ref);
        if (gpu > 0) std::printf("native / vulkan     %.1fx\n", nat / gpu);
        if (ref > 0) std::printf("native / reference  %.1fx\n", nat / ref);
    }
    return 0;
}

}  // namespace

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
    if (argv[0] == "projection") return bench_projection_cmd(rest);
    if (argv[0] == "encode") return bench_encode_cmd(rest);
    if (argv[0] == "train") return bench_train(rest);
    if (argv[0] == "sources") return bench_sources(rest);
    if (argv[0] == "decode") return bench_decode(rest);
    if (argv[0] == "dfmf") return bench_dfmf(rest);
    if (argv[0] == "ceiling") return bench_ceiling(rest);
    throw cli::UsageError("unknown benchmark '" + argv[0] + "' (projection, encode, train, sources, decode, dfmf, ceiling)");
}

}  // namespace btfz::cmd
