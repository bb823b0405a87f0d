// btfz bench decode: texel evaluations per second through the C API (CPU: single calls and batches,
// one thread and all) and on a Vulkan device through btfz_decode.glsl (engine::GpuDecoder), beside
// the bound that the machine's ceilings measured in the same run imply.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "btfz/btfz.h"
#include "btfz/engine/bench.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/decoder.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/pipeline/params.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Multiply-add pairs per second of one core in scalar float code: eight independent chains so that
// latency does not bind. Not vectorised, so the figure is the scalar ceiling. The bound is
// stated against it; the evaluator's term loops are 8 lanes wide where the CPU has AVX2 (gathers,
// format/src/evaluate.cpp), so vector_madd_per_s below is the stricter bound, reported beside it.
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-tree-vectorize")))
#endif
double scalar_madd_per_s() {
    volatile float seed = 1.f, mul = 0.9999999f, add = 1e-7f;
    float a0 = seed, a1 = seed + 1, a2 = seed + 2, a3 = seed + 3, a4 = seed + 4, a5 = seed + 5, a6 = seed + 6, a7 = seed + 7;
    const float m = mul, c = add;
    double best = 0;
    for (int rep = 0; rep < 3; ++rep) {
        const uint64_t n = 50'000'000;
        const auto t0 = Clock::now();
        for (uint64_t i = 0; i < n; ++i) {
            a0 = a0 * m + c; a1 = a1 * m + c; a2 = a2 * m + c; a3 = a3 * m + c;
            a4 = a4 * m + c; a5 = a5 * m + c; a6 = a6 * m + c; a7 = a7 * m + c;
        }
        best = std::max(best, 8.0 * double(n) / seconds_since(t0));
    }
    seed = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;  // keeps the chains alive
    return best;
}

// The same with 8-float vectors (AVX2, the evaluator's lane count), 8 independent chains; 0 where
// the CPU has no AVX2 (the evaluator then runs its scalar loop, and the scalar bound applies).
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
typedef float v8f __attribute__((vector_size(32)));
__attribute__((target("avx2"))) double vector_madd_avx2() {
    volatile float seed = 1.f, mul = 0.9999999f, add = 1e-7f;
    v8f a[8];
    for (int j = 0; j < 8; ++j)
        for (int l = 0; l < 8; ++l) a[j][l] = seed + float(j * 8 + l);
    const v8f m = v8f{} + float(mul), c = v8f{} + float(add);
    double best = 0;
    for (int rep = 0; rep < 3; ++rep) {
        const uint64_t n = 20'000'000;
        const auto t0 = Clock::now();
        for (uint64_t i = 0; i < n; ++i)
            for (int j = 0; j < 8; ++j) a[j] = a[j] * m + c;
        best = std::max(best, 64.0 * double(n) / seconds_since(t0));
    }
    float sum = 0;
    for (int j = 0; j < 8; ++j)
        for (int l = 0; l < 8; ++l) sum += a[j][l];
    seed = sum;  // keeps the chains alive
    return best;
}
double vector_madd_per_s() { return __builtin_cpu_supports("avx2") ? vector_madd_avx2() : 0.0; }
#else
double vector_madd_per_s() { return 0.0; }
#endif

// A material of the given shape with every patch holding exactly tau_c coefficients (the most work
// a decoder can meet at that tau; real encodes stop earlier on easy patches).
Material bench_material(uint32_t size, const Shape& s, uint32_t K, const std::vector<uint32_t>& tau, uint32_t seed) {
    std::mt19937 rng(seed);
    Material m;
    m.width = m.height = size;
    m.m1 = s.m1;
    m.m2 = s.m2;
    for (uint32_t i = 0; i < s.nL; ++i) m.lights.push_back(Direction{1.4f * float(i) / float(s.nL), 2.4f * float(i)});
    for (uint32_t i = 0; i < s.nV; ++i) m.views.push_back(Direction{1.4f * float(i) / float(s.nV), 2.0f * float(i)});
    for (auto& d : m.lights) d.phi = std::fmod(d.phi, 6.28f);
    for (auto& d : m.views) d.phi = std::fmod(d.phi, 6.28f);
    m.K = K;
    m.pre.normalize = true;
    std::uniform_real_distribution<float> u(-0.1f, 0.1f);
    for (uint64_t j = 0; j < uint64_t(s.nL) * s.nV; ++j) {
        m.pre.mean.push_back(u(rng));
        m.pre.stddev.push_back(0.5f + u(rng));
    }
    m.writer = "btfz bench decode";
    m.settings = "{}";
    std::uniform_int_distribution<uint32_t> loc(0, uint32_t(s.size() - 1));
    std::normal_distribution<float> val(0.f, 0.05f);
    const char* names = "YUV";
    for (size_t c = 0; c < tau.size(); ++c) {
        SparseChannel ch;
        ch.name = names[c];
        ch.tau = tau[c];
        ch.epsilon = 1e-5f;
        ch.ensemble.K = K;
        ch.ensemble.shape = s;
        for (int j = 0; j < 4; ++j) {
            const uint64_t n = uint64_t(s.dim(j)) * s.dim(j) * K;
            const float scale = 1.f / std::sqrt(float(s.dim(j)));
            for (uint64_t i = 0; i < n; ++i) ch.ensemble.mode[j].push_back(half_to_float(float_to_half(scale * 2.f * u(rng) * 5.f)));
        }
        for (uint32_t p = 0; p < m.patch_count(); ++p) {
            ch.membership.push_back(uint8_t(rng() % K));
            ch.counts.push_back(uint16_t(tau[c]));
            std::set<uint32_t> used;
            while (used.size() < tau[c]) used.insert(loc(rng));
            std::vector<uint16_t> v;
            for (uint32_t i = 0; i < tau[c]; ++i) v.push_back(float_to_half(val(rng)));
            std::sort(v.begin(), v.end(), [](uint16_t a, uint16_t b) { return (a & 0x7fff) > (b & 0x7fff); });
            ch.locations.insert(ch.locations.end(), used.begin(), used.end());
            ch.values.insert(ch.values.end(), v.begin(), v.end());
        }
        m.channels.push_back(std::move(ch));
    }
    return m;
}

// Calls f(n) (n evaluations) with growing n until one call lasts min_s, then twice more at that n;
// the best of the three in evaluations per second. Best of 3, as the multiply-add ceiling is
// measured: on a shared machine a single run can lose half its time to other processes, and the
// ratio to the bound then measures the load rather than the decoder.
template <class F>
double rate(F f, double min_s, size_t start, size_t most) {
    size_t n = start;
    for (;;) {
        auto t0 = Clock::now();
        f(n);
        double s = seconds_since(t0);
        if (s >= min_s || n >= most) {
            double best = double(n) / s;
            for (int rep = 0; rep < 2; ++rep) {
                t0 = Clock::now();
                f(n);
                s = seconds_since(t0);
                best = std::max(best, double(n) / s);
            }
            return best;
        }
        n = std::min(most, size_t(double(n) * std::max(2.0, 1.2 * min_s / std::max(s, 1e-6))));
    }
}

void check(int r, const char* what) {
    if (r != BTFZ_OK) throw std::runtime_error(std::string(what) + ": " + btfz_result_name(r) + ": " + btfz_error_message());
}

struct Row {  // one way of evaluating (sampled or Eq. 1) at one tau
    double single = 0, batch = 0, threads = 0, gpu = 0;
};

}  // namespace

int bench_decode(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-vulkan"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "size", "seconds", "queries", "no-vulkan"});
    if (a.has("help")) {
        std::printf("btfz bench decode [--shape 10x10x151x151] [--dicts 8] [--size 100] [--seconds 0.3]\n"
                    "                  [--queries frame|random] [--device SEL] [--no-vulkan] [--json]\n"
                    "Texel evaluations (linear RGB of one texel at one light and view) per second at tau 32,32,32\n"
                    "and 885,64,64 (every patch full): on the CPU through the C API (btfz_eval_* one query per call\n"
                    "on one thread; btfz_eval_*_batch on one thread and on all), and on a Vulkan device through\n"
                    "btfz_decode.glsl (engine::GpuDecoder: upload of the queries and readback included), at sampled\n"
                    "directions and with Eq. 1 interpolation (4 taps). Beside each: the work per evaluation\n"
                    "(FLOP: 5 per coefficient term sampled, 12 per term with Eq. 1's taps), the bound from the\n"
                    "ceilings measured in this run (CPU: scalar multiply+add rate of one core x threads; device:\n"
                    "the engine's GEMM GFLOP/s), the ratio, and milliseconds per 1920x1080 frame of evaluations.\n"
                    "Each rate is the best of 3 runs of at least --seconds (as the ceilings are best of 3).\n"
                    "Queries: random texels; --queries frame (default) keeps the light and view of 4096 queries in\n"
                    "a row, as a frame lit by one light and seen from afar does; random draws them per query (every\n"
                    "term then reads dictionary rows that are rarely in cache: the worst case).\n");
        return 0;
    }
    const std::string shape = a.get("shape", "10x10x151x151");
    const Shape s = pipeline::parse_shape("shape", shape);
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    const uint32_t size = uint32_t(a.get_int("size", 100));
    const double min_s = a.get_double("seconds", 0.3);
    pipeline::check_K("dicts", K);
    if (size < 1 || size > 4096) throw cli::UsageError("--size must be 1..4096 texels");
    if (!(min_s > 0 && min_s <= 60)) throw cli::UsageError("--seconds must be in (0, 60]");
    const bool json = a.has("json");
    const std::string qmode = a.get("queries", "frame");
    if (qmode != "frame" && qmode != "random") throw cli::UsageError("--queries must be frame or random");
    const size_t run = qmode == "frame" ? 4096 : 1;  // queries sharing one light and view

    BenchTargets t = bench_targets(a);
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    const double madd = scalar_madd_per_s();
    const double vmadd = vector_madd_per_s();  // 0: no AVX2
    const double gemm = t.vulkan ? engine::gemm_gflops(*t.vulkan) : 0.0;
    const std::string dev = t.vulkan ? t.vulkan->info().name : "none (" + t.why_no_vulkan + ")";
    const double frame = 1920.0 * 1080.0;

    std::vector<std::vector<uint32_t>> taus = {{32, 32, 32}, {885, 64, 64}};
    std::string json_rows;
    if (!json)
        std::printf("decode of %ux%u texels, shape %ux%ux%ux%u, K = %u, %s queries\nCPU: %u threads, scalar multiply+add %.2f GFLOP/s per core (8-lane vector %.2f); device: %s%s\n",
                    size, size, s.m1, s.m2, s.nL, s.nV, K, qmode.c_str(), hw, 2.0 * madd * 1e-9, 2.0 * vmadd * 1e-9, dev.c_str(),
                    t.vulkan ? (", GEMM " + std::to_string(gemm).substr(0, 6) + " GFLOP/s").c_str() : "");
    for (const auto& tau : taus) {
        for (uint32_t x : tau)
            if (uint64_t(x) > s.size()) throw cli::UsageError("tau " + std::to_string(x) + " exceeds the shape's " + std::to_string(s.size()) + " elements");
        const Material m = bench_material(size, s, K, tau, 5);
        const std::vector<uint8_t> bytes = write_material_memory(m);
        btfz_file* f = nullptr;
        check(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &f), "opening the bench material");
        const uint64_t terms = uint64_t(tau[0]) + tau[1] + tau[2];

        // A fixed set of random queries, used cyclically (chunks of `pool`) for longer runs.
        std::mt19937 rng(9);
        const size_t pool = 1 << 18, most = size_t(1) << 28;
        std::vector<btfz_sample_query> sq(pool);
        std::vector<btfz_direction_query> dq(pool);
        std::uniform_real_distribution<float> th(0.f, 1.4f), ph(-3.1f, 3.1f);
        for (size_t i = 0; i < pool; ++i) {
            sq[i] = btfz_sample_query{uint32_t(rng() % size), uint32_t(rng() % size), uint32_t(rng() % s.nL), uint32_t(rng() % s.nV)};
            dq[i] = btfz_direction_query{sq[i].x, sq[i].y, th(rng), ph(rng), th(rng), ph(rng)};
            if (i % run != 0) {  // the directions of the run's first query
                const size_t f0 = i - i % run;
                sq[i].light = sq[f0].light;
                sq[i].view = sq[f0].view;
                dq[i].light_theta = dq[f0].light_theta;
                dq[i].light_phi = dq[f0].light_phi;
                dq[i].view_theta = dq[f0].view_theta;
                dq[i].view_phi = dq[f0].view_phi;
            }
        }
        std::vector<float> out(3 * pool);
        auto chunks = [pool](size_t n, auto&& body) {
            for (size_t done = 0; done < n; done += pool) body(std::min(pool, n - done));
        };
        Row r[2];
        // Sampled pairs.
        r[0].single = rate([&](size_t n) {
            for (size_t j = 0; j < n; ++j) {
                const size_t i = j % pool;
                check(btfz_eval_sampled(f, sq[i].x, sq[i].y, sq[i].light, sq[i].view, &out[3 * i]), "eval");
            }
        }, min_s, 256, most);
        r[0].batch = rate([&](size_t n) { chunks(n, [&](size_t c) { check(btfz_eval_sampled_batch(f, sq.data(), c, out.data(), 1), "batch"); }); },
                          min_s, 256, most);
        r[0].threads = rate([&](size_t n) { chunks(n, [&](size_t c) { check(btfz_eval_sampled_batch(f, sq.data(), c, out.data(), 0), "batch"); }); },
                            min_s, 1024, most);
        // Eq. 1.
        r[1].single = rate([&](size_t n) {
            for (size_t j = 0; j < n; ++j) {
                const size_t i = j % pool;
                check(btfz_eval_direction(f, dq[i].x, dq[i].y, dq[i].light_theta, dq[i].light_phi, dq[i].view_theta, dq[i].view_phi,
                                          &out[3 * i]), "eval");
            }
        }, min_s, 64, most);
        r[1].batch = rate([&](size_t n) { chunks(n, [&](size_t c) { check(btfz_eval_direction_batch(f, dq.data(), c, out.data(), 1), "batch"); }); },
                          min_s, 64, most);
        r[1].threads = rate([&](size_t n) { chunks(n, [&](size_t c) { check(btfz_eval_direction_batch(f, dq.data(), c, out.data(), 0), "batch"); }); },
                            min_s, 256, most);
        btfz_close(f);
        if (t.vulkan) {
            engine::GpuDecoder dec(*t.vulkan, m);
            std::vector<engine::TexelQuery> q(pool);
            for (size_t i = 0; i < pool; ++i) {
                q[i].x = sq[i].x;
                q[i].y = sq[i].y;
                q[i].light = sq[i].light;
                q[i].view = sq[i].view;
                q[i].light_dir = Direction{dq[i].light_theta, dq[i].light_phi};
                q[i].view_dir = Direction{dq[i].view_theta, dq[i].view_phi};
            }
            std::vector<engine::TexelQuery> part;
            auto gpu = [&](bool eq1) {
                part.assign(q.begin(), q.begin() + 256);
                (void)(eq1 ? dec.rgb(part) : dec.rgb_sampled(part));  // warm-up: pipelines, first upload
                return rate([&](size_t n) {
                    chunks(n, [&](size_t c) {
                        part.assign(q.begin(), q.begin() + c);
                        (void)(eq1 ? dec.rgb(part) : dec.rgb_sampled(part));
                    });
                }, min_s, 4096, most);
            };
            r[0].gpu = gpu(false);
            r[1].gpu = gpu(true);
        }
        for (int mode = 0; mode < 2; ++mode) {
            // FLOPs per evaluation as the CPU evaluator performs them: sampled, 4 multiplies and an
            // add per term; Eq. 1, 12 per term (the four taps share s U1 U2 and the U3 factors:
            // 2 + 2 multiplies, then a multiply and an add per tap). The include does about 21 per
            // term in both modes (one generic two-by-two-tap loop), so the device ratio is conservative.
            const uint64_t ops = terms * (mode ? 12 : 5);
            const double cpu_bound = 2.0 * madd / double(ops), threads_bound = cpu_bound * hw;
            const double vector_bound = 2.0 * vmadd / double(ops);
            const double gpu_bound = gemm * 1e9 / double(ops);
            const Row& w = r[mode];
            const char* name = mode ? "eq1" : "sampled";
            if (json) {
                char buf[1600];
                std::snprintf(buf, sizeof buf,
                              "%s{\"tau\": [%u, %u, %u], \"mode\": \"%s\", \"queries\": \"%s\", \"ops_per_eval\": %llu, "
                              "\"cpu_evals_per_s\": %.1f, \"cpu_batch_evals_per_s\": %.1f, \"cpu_threads_evals_per_s\": %.1f, "
                              "\"gpu_evals_per_s\": %.1f, \"cpu_bound_evals_per_s\": %.1f, \"cpu_threads_bound_evals_per_s\": %.1f, "
                              "\"gpu_bound_evals_per_s\": %.1f, \"ratio_to_bound\": {\"cpu\": %.4f, \"cpu_batch\": %.4f, "
                              "\"cpu_threads\": %.4f, \"gpu\": %.4f}, \"cpu_vector_bound_evals_per_s\": %.1f, "
                              "\"ratio_to_vector_bound\": {\"cpu\": %.4f, \"cpu_batch\": %.4f}, \"ms_per_1080p_frame\": {\"cpu_threads\": %.2f, \"gpu\": %.2f}}",
                              json_rows.empty() ? "" : ", ", tau[0], tau[1], tau[2], name, qmode.c_str(), (unsigned long long)ops, w.single,
                              w.batch, w.threads, w.gpu, cpu_bound, threads_bound, gpu_bound, w.single / cpu_bound,
                              w.batch / cpu_bound, w.threads / threads_bound, gemm > 0 ? w.gpu / gpu_bound : 0.0,
                              vector_bound, vector_bound > 0 ? w.single / vector_bound : 0.0,
                              vector_bound > 0 ? w.batch / vector_bound : 0.0, 1e3 * frame / w.threads, w.gpu > 0 ? 1e3 * frame / w.gpu : 0.0);
                json_rows += buf;
            } else {
                std::printf("\ntau %u,%u,%u %s: %llu FLOP per evaluation\n", tau[0], tau[1], tau[2],
                            mode ? "Eq. 1 (4 taps)" : "sampled", (unsigned long long)ops);
                std::printf("  CPU single calls, 1 thread  %12.0f evals/s  bound %12.0f  ratio %.3f\n", w.single, cpu_bound, w.single / cpu_bound);
                std::printf("  CPU batch,        1 thread  %12.0f evals/s  bound %12.0f  ratio %.3f\n", w.batch, cpu_bound, w.batch / cpu_bound);
                if (vector_bound > 0)
                    std::printf("  against the 8-lane vector multiply+add bound %12.0f: single %.3f, batch %.3f\n", vector_bound,
                                w.single / vector_bound, w.batch / vector_bound);
                std::printf("  CPU batch, %2u threads       %12.0f evals/s  bound %12.0f  ratio %.3f  %.1f ms per 1920x1080\n", hw,
                            w.threads, threads_bound, w.threads / threads_bound, 1e3 * frame / w.threads);
                if (t.vulkan)
                    std::printf("  device                      %12.0f evals/s  bound %12.0f  ratio %.3f  %.1f ms per 1920x1080\n",
                                w.gpu, gpu_bound, w.gpu / gpu_bound, 1e3 * frame / w.gpu);
            }
        }
    }
    if (json)
        std::printf("{\"device\": \"%s\", \"cpu_threads\": %u, \"cpu_flops_per_s\": %.4g, \"cpu_vector_flops_per_s\": %.4g, \"gpu_gemm_gflops\": %.3f, "
                    "\"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"size\": %u, \"queries\": \"%s\", \"results\": [%s]}\n",
                    cli::json_escape(dev).c_str(), hw, 2.0 * madd, 2.0 * vmadd, gemm, s.m1, s.m2, s.nL, s.nV, K, size, qmode.c_str(), json_rows.c_str());
    return 0;
}

}  // namespace btfz::cmd
