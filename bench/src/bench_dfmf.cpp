// btfz bench dfmf: the statistics pass (io::compute_statistics, every value of the file once) over a
// synthetic full-rank Bonn DFMF file, through the reader's float matrix-product path and through the
// former scalar path (one double dot product per value, one thread), beside the BLAS sgemm rate of
// the reader's product shape measured in the same run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "btfz/engine/native.hpp"
#include "btfz/io/bonn_btf.hpp"
#include "btfz/io/preprocess.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A Bonn DFMF file (the layout io/src/bonn_btf.cpp reads: signature !DFMF08FCR, meta block v4,
// sampling, size, no rotations, colour model 0, then per channel S, U and SxV in float), written as a
// stream: U (nL nV x k) and SxV (W H x k) uniform in (0, 1) / sqrt(k), so every value is positive
// (the statistics pass takes logarithms), about 0.25, and the factorisation has full rank k.
void write_synthetic_dfmf(const std::string& path, uint32_t W, uint32_t H, uint32_t D, uint32_t k) {
    std::ofstream f(path, std::ios::binary);
    if (!f) throw std::runtime_error(path + ": cannot create the benchmark file");
    auto put = [&](const auto& v) { f.write(reinterpret_cast<const char*>(&v), sizeof v); };
    f.write("!DFMF08FCR", 10);
    const std::string xml = "<btf/>";
    const uint32_t meta = 4 + 4 + 3 * 80 + 4 + 12 + 4 + 4 + uint32_t(xml.size()) + 4 + 3 * 5;
    put(meta);
    put(uint32_t(4));  // version
    char text[80] = {0};
    for (int i = 0; i < 3; ++i) f.write(text, 80);
    put(1.f);  // ppmm
    for (int i = 0; i < 3; ++i) put(1.f);  // rgb scale
    put(uint32_t(0));  // cosine flag
    put(uint32_t(xml.size()));
    f.write(xml.data(), std::streamsize(xml.size()));
    put(uint32_t(3));
    for (char c : {'R', 'G', 'B'}) {
        put(uint32_t(1));
        f.write(&c, 1);
    }
    // D distinct directions above the horizon, the same list for lights and views.
    std::vector<std::pair<float, float>> dirs(D);
    for (uint32_t i = 0; i < D; ++i)
        dirs[i] = {0.05f + 1.4f * float(i) / float(D), float(std::fmod(2.39996 * i, 2 * M_PI) - M_PI)};
    put(D);
    for (uint32_t v = 0; v < D; ++v) {
        put(dirs[v].first);
        put(dirs[v].second);
        put(D);
        for (uint32_t l = 0; l < D; ++l) {
            put(dirs[l].first);
            put(dirs[l].second);
        }
    }
    put(W);
    put(H);
    put(uint32_t(0));  // rotations
    put(k);            // component count
    put(int32_t(0));   // colour model: RGB
    for (int i = 0; i < 3; ++i) put(0.f);
    for (int i = 0; i < 9; ++i) put(i % 4 == 0 ? 1.f : 0.f);
    uint64_t rng = 0x9E3779B97F4A7C15ull;
    const float scale = 1.f / std::sqrt(float(k));
    std::vector<float> buf;
    auto block = [&](uint64_t n) {  // n random factors
        buf.resize(std::min<uint64_t>(n, 1 << 20));
        while (n) {
            const uint64_t m = std::min<uint64_t>(n, buf.size());
            for (uint64_t i = 0; i < m; ++i) {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                buf[i] = (float(rng >> 40) + 0.5f) * (1.f / 16777216.f) * scale;
            }
            f.write(reinterpret_cast<const char*>(buf.data()), std::streamsize(m * sizeof(float)));
            n -= m;
        }
    };
    const uint32_t rows = D * D, cols = W * H;
    for (int c = 0; c < 3; ++c) {
        put(uint8_t(4));
        put(k);
        put(rows);
        put(cols);
        for (uint32_t q = 0; q < k; ++q) put(1.f);  // S: not applied by readers
        block(uint64_t(rows) * k);
        block(uint64_t(cols) * k);
    }
    if (!f.flush()) throw std::runtime_error(path + ": write error (disk full?)");
}

// The first `rows` texel rows of a source: the statistics pass over it is the full pass's work on
// that share of the texels (for timing the scalar path on a subset).
class TopRows : public io::Source {
public:
    TopRows(const io::Source& s, uint32_t rows) : s_(s), rows_(rows) {}
    uint32_t width() const override { return s_.width(); }
    uint32_t height() const override { return rows_; }
    const std::vector<Direction>& lights() const override { return s_.lights(); }
    const std::vector<Direction>& views() const override { return s_.views(); }
    std::string describe() const override { return s_.describe() + ", first " + std::to_string(rows_) + " rows"; }
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override {
        // Callers stay inside [0, rows): clamping to our height is the caller's edge rule.
        if (y0 < 0 || y0 + int64_t(h) > int64_t(rows_)) throw std::runtime_error("TopRows: read outside the rows");
        s_.read_rgb(x0, y0, w, h, out);
    }

private:
    const io::Source& s_;
    uint32_t rows_;
};

double timed_statistics(const io::Source& s) {
    const auto t0 = Clock::now();
    const Preprocess pre = io::compute_statistics(s, io::PreprocessOptions{});
    const double sec = seconds_since(t0);
    for (float m : pre.mean)
        if (!std::isfinite(m)) throw std::runtime_error("bench dfmf: a statistic is not finite");
    return sec;
}

// The reads of the statistics pass alone (its blocks: io/src/preprocess.cpp block_side), without the
// pass's own log/YUV transform and sums: the reader's share of the pass.
double timed_reads(const io::Source& s) {
    const uint32_t W = s.width(), H = s.height();
    const uint64_t pairs = uint64_t(s.lights().size()) * s.views().size();
    const uint32_t B = uint32_t(std::clamp(std::sqrt(32.0 * 1024 * 1024 / (12.0 * double(pairs))), 1.0, 64.0));
    std::vector<float> buf(size_t(3) * B * B * pairs);
    const auto t0 = Clock::now();
    for (uint32_t by = 0; by < H; by += B)
        for (uint32_t bx = 0; bx < W; bx += B) s.read_rgb(bx, by, std::min(B, W - bx), std::min(B, H - by), buf.data());
    return seconds_since(t0);
}

// The compressor's second pass: every 10 x 10 patch through io::PatchStream (normalised with `pre`).
double timed_patches(const io::Source& s, const Preprocess& pre) {
    io::PatchStream ps(s, pre, 10, 10);
    const uint64_t n = ps.shape().size();
    std::vector<float> c0(n), c1(n), c2(n);
    const auto t0 = Clock::now();
    for (uint32_t p = 0; p < ps.patch_count(); ++p) ps.read(p, 1, c0.data(), c1.data(), c2.data());
    return seconds_since(t0);
}

}  // namespace

int bench_dfmf(const Argv& argv) {
    cli::Args a(argv, {"json", "help"});
    a.allow_only({"json", "help", "size", "directions", "rank", "scalar-rows", "dir", "tile", "repeats"});
    if (a.has("help")) {
        std::printf(
            "btfz bench dfmf [--size 100] [--directions 37] [--rank full|K] [--scalar-rows 4|all] [--tile N] [--repeats 3]\n"
            "                [--dir TMP] [--json]\n"
            "Writes a synthetic Bonn DFMF file (SIZE x SIZE texels, DIRECTIONS x DIRECTIONS light/view\n"
            "pairs, K components per channel: by default full rank, min(pairs, texels)) into a temporary\n"
            "folder under --dir (default: the system's), and times the statistics pass (every value of the\n"
            "file once) through the reader's matrix-product path (float sgemm, BTFZ_THREADS threads) and\n"
            "through the former scalar path (a double dot product per value, one thread). The scalar path\n"
            "runs on the first --scalar-rows texel rows and is extrapolated by the texel count (say all to\n"
            "run it whole: minutes at the default shape); the matrix-product path is timed on the same rows\n"
            "too, and the two paths' values there are compared. Prints the reconstruction's GFLOP/s\n"
            "(2 k per value) beside the BLAS sgemm rate of the reader's product shape measured in this\n"
            "run, and the ratio. --tile sets the texels per product (default: the reader's choice, about\n"
            "4 MiB of SxV floats per channel). The matrix-product timings are the best of --repeats runs\n"
            "(the machine may be shared); the scalar one is a single run. The file is removed afterwards.\n");
        return 0;
    }
    const long long size = a.get_int("size", 100), D = a.get_int("directions", 37);
    if (size < 1 || size > 4096) throw cli::UsageError("--size must be 1..4096 texels");
    if (D < 1 || D > 300) throw cli::UsageError("--directions must be 1..300");
    const uint64_t pairs = uint64_t(D) * D, texels = uint64_t(size) * size;
    const uint64_t full = std::min(pairs, texels);
    const std::string rank_s = a.get("rank", "full");
    const long long K = rank_s == "full" ? (long long)std::min<uint64_t>(full, 4096) : cli::Args::parse_int("rank", rank_s);
    if (K < 1 || K > 4096) throw cli::UsageError("--rank must be full or 1..4096 (the reader's limit)");
    const std::string rows_s = a.get("scalar-rows", "4");
    const long long srows = rows_s == "all" ? size : cli::Args::parse_int("scalar-rows", rows_s);
    if (srows < 1 || srows > size) throw cli::UsageError("--scalar-rows must be all or 1..SIZE");
    const double bytes = 3.0 * (double(pairs) + double(texels) + 1) * double(K) * 4;
    if (bytes > 8e9) throw cli::UsageError("the benchmark file would take " + std::to_string(bytes / 1e9) + " GB (limit 8)");
    const bool json = a.has("json");
    const long long tile_opt = a.get_int("tile", 0);
    const long long repeats = a.get_int("repeats", 3);
    if (repeats < 1 || repeats > 100) throw cli::UsageError("--repeats must be 1..100");
    if (tile_opt < 0 || tile_opt > (1 << 24)) throw cli::UsageError("--tile must be 0 (the reader's choice) to 2^24 texels");

    namespace fs = std::filesystem;
    const fs::path base = a.has("dir") ? fs::path(a.get("dir")) : fs::temp_directory_path();
    const fs::path dir = base / ("btfz-bench-dfmf-" + std::to_string(getpid()));
    fs::create_directories(dir);
    struct Cleanup {
        fs::path p;
        ~Cleanup() {
            std::error_code ec;
            fs::remove_all(p, ec);
        }
    } cleanup{dir};
    const std::string path = (dir / "bench.btf").string();
    const uint32_t threads = io::dfmf_threads();
    const std::string machine = engine::native_description(threads);
    if (!json) std::fprintf(stderr, "writing %s (%.0f MB)...\n", path.c_str(), bytes / 1e6);
    write_synthetic_dfmf(path, uint32_t(size), uint32_t(size), uint32_t(D), uint32_t(K));

    const io::BonnBtfSource gemm(path, {io::DfmfDecode::gemm, threads, uint32_t(tile_opt)});
    const io::BonnBtfSource scalar(path, {io::DfmfDecode::scalar, 1, 0});
    const double flops = 2.0 * double(gemm.multiply_adds());

    // The subset first: both paths on the same rows, and their values compared on one band.
    if (!json) std::fprintf(stderr, "scalar path on %lld of %lld rows...\n", srows, size);
    const TopRows sub_s(scalar, uint32_t(srows)), sub_g(gemm, uint32_t(srows));
    const double sub_scalar = timed_statistics(sub_s);
    auto best_of = [&](auto&& f) {
        double best = f();
        for (long long i = 1; i < repeats; ++i) best = std::min(best, f());
        return best;
    };
    const double sub_gemm = best_of([&] { return timed_statistics(sub_g); });
    double max_diff = 0, max_val = 0;
    {
        const uint32_t band = uint32_t(std::min<long long>(srows, 2));
        std::vector<float> va(3 * pairs * size * band), vb(va.size());
        scalar.read_rgb(0, 0, uint32_t(size), band, va.data());
        gemm.read_rgb(0, 0, uint32_t(size), band, vb.data());
        for (size_t i = 0; i < va.size(); ++i) {
            max_diff = std::max(max_diff, double(std::fabs(va[i] - vb[i])));
            max_val = std::max(max_val, double(std::fabs(va[i])));
        }
    }
    const double share = double(srows) / double(size);
    const double before = sub_scalar / share;
    const bool extrapolated = srows < size;

    if (!json) std::fprintf(stderr, "matrix-product path, full pass...\n");
    const double after = srows == size ? sub_gemm : best_of([&] { return timed_statistics(gemm); });
    const double achieved = flops / after / 1e9;
    const double reads = best_of([&] { return timed_reads(gemm); });
    const Preprocess pre = io::compute_statistics(gemm, io::PreprocessOptions{});
    const double patches = best_of([&] { return timed_patches(gemm, pre); });

    // The BLAS on the reader's product: C (pairs x tile) = U (pairs x k) * S^T, tile = the texels of
    // one product (about 4 MiB of SxV floats, bonn_btf.cpp), capped by the statistics pass's blocks.
    const uint64_t B = uint64_t(std::clamp(std::sqrt(32.0 * 1024 * 1024 / (12.0 * double(pairs))), 1.0, 64.0));
    const uint32_t tile = uint32_t(std::min<uint64_t>(
        {tile_opt ? uint64_t(tile_opt) : std::max<uint64_t>(1, (uint64_t(1) << 20) / uint64_t(K)), texels, B * B}));
    if (!json) std::fprintf(stderr, "sgemm %llu x %u x %lld...\n", (unsigned long long)pairs, tile, K);
    const double sgemm = io::dfmf_sgemm_gflops(uint32_t(pairs), tile, uint32_t(K), threads, 1.0);
    const double ratio = achieved / sgemm;

    if (json) {
        std::printf("{\"machine\": \"%s\", \"threads\": %u, \"size\": %lld, \"directions\": %lld, \"pairs\": %llu, "
                    "\"rank\": %lld, \"repeats\": %lld, \"file_bytes\": %.0f, \"flops\": %.6e, "
                    "\"before\": {\"path\": \"scalar\", \"threads\": 1, \"seconds\": %.3f, \"extrapolated\": %s, "
                    "\"measured_rows\": %lld, \"measured_seconds\": %.3f, \"gflops\": %.4f}, "
                    "\"after\": {\"path\": \"gemm\", \"threads\": %u, \"seconds\": %.3f, \"gflops\": %.3f, "
                    "\"subset_seconds\": %.4f, \"reads_seconds\": %.3f, \"reads_gflops\": %.3f, \"patches_seconds\": %.3f, \"patches_gflops\": %.3f}, "
                    "\"speedup\": %.2f, \"subset_speedup\": %.2f, "
                    "\"sgemm\": {\"m\": %llu, \"n\": %u, \"k\": %lld, \"gflops\": %.3f}, \"ratio_to_sgemm\": %.4f, "
                    "\"max_abs_difference\": %.3e, \"max_abs_value\": %.3e}\n",
                    cli::json_escape(machine).c_str(), threads, size, D, (unsigned long long)pairs, K, repeats, bytes, flops,
                    before, extrapolated ? "true" : "false", srows, sub_scalar, flops / before / 1e9, threads, after,
                    achieved, sub_gemm, reads, flops / reads / 1e9, patches, flops / patches / 1e9, before / after, sub_scalar / sub_gemm, (unsigned long long)pairs, tile, K,
                    sgemm, ratio, max_diff, max_val);
        return cli::kOk;
    }
    std::printf("machine: %s\n", machine.c_str());
    std::printf("DFMF %lldx%lld texels, %lldx%lld directions (%llu pairs), k = %lld per channel%s, %.0f MB\n", size,
                size, D, D, (unsigned long long)pairs, K, (uint64_t(K) == full ? " (full rank)" : ""), bytes / 1e6);
    std::printf("statistics pass: %.3g GFLOP of reconstruction (2 k per value, 3 channels)\n", flops / 1e9);
    std::printf("  before (scalar, 1 thread):      %9.2f s%s  %7.2f GFLOP/s\n", before,
                extrapolated ? (" (extrapolated from " + std::to_string(srows) + " of " + std::to_string(size) +
                                " rows: " + std::to_string(sub_scalar).substr(0, 6) + " s)").c_str()
                             : "",
                flops / before / 1e9);
    std::printf("  after  (sgemm, %u thread%s):     %9.2f s  %7.2f GFLOP/s   speedup %.1fx (best of %lld)\n", threads,
                threads == 1 ? "" : "s", after, achieved, before / after, repeats);
    std::printf("  of which the reader (read_rgb of the pass's blocks): %.2f s, %.2f GFLOP/s = %.0f%% of sgemm\n", reads,
                flops / reads / 1e9, 100 * flops / reads / 1e9 / sgemm);
    std::printf("  every 10x10 patch (io::PatchStream, compress's second pass): %.2f s, %.2f GFLOP/s\n", patches,
                flops / patches / 1e9);
    std::printf("  same %lld rows, both paths:    %.3f s scalar, %.3f s sgemm (%.1fx)\n", srows, sub_scalar, sub_gemm,
                sub_scalar / sub_gemm);
    std::printf("  BLAS sgemm %llux%ux%lld, %u thread%s: %.2f GFLOP/s; the pass reaches %.0f%% of it\n",
                (unsigned long long)pairs, tile, K, threads, threads == 1 ? "" : "s", sgemm, 100 * ratio);
    std::printf("  values of both paths (first rows): max |difference| %.2e, max |value| %.2e\n", max_diff, max_val);
    return cli::kOk;
}

}  // namespace btfz::cmd
