// btfz bench sources: peak resident memory of streaming a material, and of compressing it through
// the pipeline's streaming writer, at several sizes (each run in its own child process).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/engine/native.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

struct SourceRun {
    double seconds = 0, stats_seconds = 0;
    uint64_t patches = 0, bytes = 0;
    long peak_kib = 0;
};

// The child's work: a streaming pass (statistics, then every patch in batches), or a whole
// compress into a scratch file (tiles streamed to disk as encoded).
SourceRun work(const std::string& spec, uint32_t batch, bool compress, const std::string& scratch) {
    SourceRun r;
    const auto t0 = std::chrono::steady_clock::now();
    if (compress) {
        pipeline::CompressParams p;
        p.default_ensemble = false;
        p.dicts = 2;
        p.tau = std::array<uint32_t, 3>{16, 4, 4};
        p.batch = batch;
        const auto rep = pipeline::compress(spec, scratch, p);
        r.patches = rep.patches;
        r.bytes = rep.bytes;
        std::filesystem::remove(scratch);
    } else {
        const auto src = io::open_source(spec);
        const Preprocess pre = io::compute_statistics(*src, io::PreprocessOptions{});
        r.stats_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        io::PatchStream ps(*src, pre, 10, 10);
        const uint64_t n = ps.shape().size();
        std::vector<float> c0(n * batch), c1(n * batch), c2(n * batch);
        for (uint32_t p = 0; p < ps.patch_count(); p += batch) {
            const uint32_t k = std::min(batch, ps.patch_count() - p);
            ps.read(p, k, c0.data(), c1.data(), c2.data());
        }
        r.patches = ps.patch_count();
    }
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

SourceRun run_child(const std::string& spec, uint32_t batch, bool compress) {
    const std::string scratch =
        (std::filesystem::temp_directory_path() / ("btfz_bench_sources." + std::to_string(::getpid()) + ".btfz")).string();
    int fd[2];
    if (pipe(fd) != 0) throw std::runtime_error("pipe failed");
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("fork failed");
    if (pid == 0) {
        close(fd[0]);
        SourceRun r;
        try {
            r = work(spec, batch, compress, scratch);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btfz bench sources: %s\n", e.what());
            _exit(3);
        }
        if (write(fd[1], &r, sizeof r) != ssize_t(sizeof r)) _exit(4);
        _exit(0);
    }
    close(fd[1]);
    SourceRun r;
    const ssize_t got = read(fd[0], &r, sizeof r);
    close(fd[0]);
    int status = 0;
    struct rusage ru {};
    wait4(pid, &status, 0, &ru);
    std::error_code ec;
    std::filesystem::remove(scratch, ec);
    if (got != ssize_t(sizeof r) || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
        throw std::runtime_error("benchmark child for " + spec + " failed");
    r.peak_kib = ru.ru_maxrss;
    return r;
}

}  // namespace

int bench_sources(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "compress"});
    a.allow_only({"json", "help", "compress", "preset", "sampling", "sizes", "batch", "seed"});
    if (a.has("help")) {
        std::printf("btfz bench sources [--preset stone] [--sampling small] [--sizes 64,400] [--batch 16] [--compress]\n"
                    "                   [--json]\n"
                    "Streams a synthetic material of each size (statistics pass, then every 10x10 patch in batches\n"
                    "of --batch data points per channel) in a child process and prints its peak resident memory;\n"
                    "memory is bounded by the batch, not the texel count, when the ratio stays near 1.\n"
                    "--compress: the whole of `btfz compress` instead (pipeline::compress, 2 random dictionaries,\n"
                    "tau 16,4,4, batch --batch): the streaming writer puts tiles on disk as they are encoded.\n");
        return 0;
    }
    const std::string preset = a.get("preset", "stone"), sampling = a.get("sampling", "small");
    const bool compress = a.has("compress");
    const long long batch = a.get_int("batch", 16);
    if (batch < 1 || batch > 4096) throw cli::UsageError("--batch must be 1..4096");
    std::vector<uint32_t> sizes;
    for (const auto& s : pipeline::split(a.get("sizes", "64,400"), ',')) {
        const long long v = pipeline::parse_int("sizes", s);
        if (v < 1 || v > 65536) throw cli::UsageError("--sizes: " + s + " is not 1..65536");
        sizes.push_back(uint32_t(v));
    }
    std::vector<SourceRun> runs;
    for (uint32_t s : sizes) {
        const std::string spec = "synth:" + preset + ",size=" + std::to_string(s) + ",sampling=" + sampling +
                                 (a.has("seed") ? ",seed=" + a.get("seed") : "");
        runs.push_back(run_child(spec, uint32_t(batch), compress));
    }
    const double ratio = double(runs.back().peak_kib) / double(runs.front().peak_kib);
    const std::string machine = engine::native_description();
    if (a.has("json")) {
        std::printf("{\"preset\": %s, \"sampling\": %s, \"batch\": %lld, \"mode\": \"%s\", \"machine\": %s, \"runs\": [",
                    json::str(preset).c_str(), json::str(sampling).c_str(), batch, compress ? "compress" : "stream",
                    json::str(machine).c_str());
        for (size_t i = 0; i < runs.size(); ++i)
            std::printf("%s{\"size\": %u, \"patches\": %llu, \"seconds\": %.3f, \"statistics_seconds\": %.3f, "
                        "\"bytes\": %llu, \"peak_rss_kib\": %ld}",
                        i ? ", " : "", sizes[i], (unsigned long long)runs[i].patches, runs[i].seconds,
                        runs[i].stats_seconds, (unsigned long long)runs[i].bytes, runs[i].peak_kib);
        std::printf("], \"peak_ratio_last_first\": %.4f}\n", ratio);
        return cli::kOk;
    }
    std::printf("synthetic %s, sampling %s, batch %lld data points per channel, %s; %s\n", preset.c_str(),
                sampling.c_str(), batch, compress ? "compress to a file" : "streaming pass", machine.c_str());
    std::printf("%10s %9s %10s %10s %12s %14s\n", "texels", "patches", "total s", "stats s", "file bytes", "peak RSS MiB");
    for (size_t i = 0; i < runs.size(); ++i)
        std::printf("%4ux%-5u %9llu %10.2f %10.2f %12llu %14.1f\n", sizes[i], sizes[i], (unsigned long long)runs[i].patches,
                    runs[i].seconds, runs[i].stats_seconds, (unsigned long long)runs[i].bytes, runs[i].peak_kib / 1024.0);
    std::printf("peak RSS ratio %ux%u / %ux%u: %.3f (texel ratio %.1f)\n", sizes.back(), sizes.back(), sizes.front(),
                sizes.front(), ratio, double(sizes.back()) * sizes.back() / (double(sizes.front()) * sizes.front()));
    return cli::kOk;
}

}  // namespace btfz::cmd
