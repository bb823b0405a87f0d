// btfz bench projection | encode: the engine's kernels on the native backend beside a Vulkan
// device, each beside its matrix-product ceiling measured in the same run.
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

int bench_projection_impl(const Argv& argv) {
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

int bench_encode_impl(const Argv& argv) {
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

int bench_projection(const Argv& argv) { return bench_projection_impl(argv); }
int bench_encode(const Argv& argv) { return bench_encode_impl(argv); }

}  // namespace btfz::cmd
