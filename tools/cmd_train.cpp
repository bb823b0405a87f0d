// btfz train: Algorithm 1 (dictionary-ensemble training) over patches streamed from any sources,
// with a live progress line, a checkpoint after every iteration (Ctrl-C safe), --resume, and an
// ensemble-only .btfz as output. btfz bench train: cost of one training iteration on the device.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "btfz/engine/bench.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/format.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_sigint(int) {
    g_stop = true;
    std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}

// The training set of one channel: patches of several sources (each normalised with its own
// statistics, as compress does), optionally an evenly spaced subset, held in memory when small
// enough and otherwise re-read from the sources batch by batch.
class SourcesTrainingSet final : public engine::TrainingSet {
public:
    struct Input {
        std::unique_ptr<io::Source> src;
        Preprocess pre;
        std::unique_ptr<io::PatchStream> stream;
    };
    SourcesTrainingSet(std::vector<Input>& in, std::vector<std::pair<uint32_t, uint32_t>> points, Shape s,
                       int channel, uint64_t cache_bytes)
        : in_(in), points_(std::move(points)), shape_(s), channel_(channel) {
        if (points_.size() * s.size() * 4 <= cache_bytes) {
            cache_.resize(points_.size() * s.size());
            fetch(0, uint32_t(points_.size()), cache_.data());
        }
    }
    Shape shape() const override { return shape_; }
    uint64_t count() const override { return points_.size(); }
    void read(uint64_t first, uint32_t n, float* out) override {
        const uint64_t N = shape_.size();
        if (!cache_.empty()) {
            std::copy(cache_.begin() + first * N, cache_.begin() + (first + n) * N, out);
            return;
        }
        fetch(first, n, out);
    }

private:
    void fetch(uint64_t first, uint32_t n, float* out) {
        const uint64_t N = shape_.size();
        for (uint32_t i = 0; i < n; ++i) {
            const auto [s, p] = points_[first + i];
            float* o[3] = {nullptr, nullptr, nullptr};
            o[channel_] = out + i * N;
            in_[s].stream->read(p, 1, o[0], o[1], o[2]);
        }
    }
    std::vector<Input>& in_;
    std::vector<std::pair<uint32_t, uint32_t>> points_;
    Shape shape_;
    int channel_;
    std::vector<float> cache_;
};

std::string hms(double s) {
    if (!(s >= 0) || s > 1e8) return "--:--:--";
    char b[32];
    const long t = long(s + 0.5);
    std::snprintf(b, sizeof b, "%02ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
    return b;
}

std::vector<std::string> split(const std::string& s, char c) {
    std::vector<std::string> out;
    std::string cur;
    for (char ch : s) {
        if (ch == c) {
            out.push_back(cur);
            cur.clear();
        } else {
            cur += ch;
        }
    }
    out.push_back(cur);
    return out;
}

const char* kTrainHelp =
    "btfz train --input SRC [--input SRC ...] --dicts K --tau T --epsilon E --out ensemble.btfz\n"
    "           [--channels Y,U,V] [--seed S] [--max-points N] [--patch 10x10] [--batch 16]\n"
    "           [--max-iterations 30] [--max-rounds 24] [--dict-tol 1e-4] [--binary-tol 1e-6]\n"
    "           [--checkpoint FILE] [--resume FILE] [--cache-mb 1024] [--device SEL]\n"
    "Trains K 4D dictionaries per channel (SparseBTF Algorithm 1: deterministic annealing from\n"
    "beta = 0.02, doubling; soft memberships; orthogonal Procrustes updates) on the patches of all\n"
    "inputs, and writes an ensemble-only .btfz for `btfz compress --ensemble`.\n"
    "--tau takes one value or one per channel (e.g. 885,64,64). --max-points takes an evenly spaced\n"
    "subset of all patches. A checkpoint (default OUT.ckpt) is written after every iteration; Ctrl-C\n"
    "stops at the last completed iteration, and --resume FILE continues to the same result.\n";

}  // namespace

int train(const Argv& argv) {
    cli::Args a(argv, {"help"});
    a.allow_only({"help", "input", "dicts", "tau", "epsilon", "out", "channels", "seed", "max-points", "patch",
                  "batch", "max-iterations", "max-rounds", "dict-tol", "binary-tol", "checkpoint", "resume",
                  "cache-mb", "device"});
    if (a.has("help")) {
        std::printf("%s", kTrainHelp);
        return 0;
    }
    const std::vector<std::string> inputs = a.all("input");
    if (inputs.empty()) throw cli::UsageError("no --input given (at least one source is needed)");
    const std::string out = a.need("out");
    engine::TrainParams base;
    const long long K = a.get_int("dicts", 8);
    if (K < 1 || K > 255) throw cli::UsageError("--dicts " + std::to_string(K) + ": K must be in 1..255");
    base.K = uint32_t(K);
    base.epsilon = float(a.get_double("epsilon", 1e-5));
    if (!(base.epsilon >= 0) || !std::isfinite(base.epsilon)) throw cli::UsageError("--epsilon must be a finite number >= 0");
    base.seed = uint64_t(a.get_int("seed", 1));
    base.batch = uint32_t(a.get_int("batch", 16));
    base.max_iterations = uint32_t(a.get_int("max-iterations", base.max_iterations));
    base.max_rounds = uint32_t(a.get_int("max-rounds", base.max_rounds));
    base.dict_tol = a.get_double("dict-tol", base.dict_tol);
    base.binary_tol = a.get_double("binary-tol", base.binary_tol);
    if (base.batch < 1 || base.max_iterations < 1 || base.max_rounds < 1)
        throw cli::UsageError("--batch, --max-iterations and --max-rounds must be >= 1");
    const long long max_points = a.get_int("max-points", 0);
    if (max_points < 0) throw cli::UsageError("--max-points must be >= 1");
    uint32_t m1 = 10, m2 = 10;
    if (a.has("patch") && std::sscanf(a.get("patch").c_str(), "%ux%u", &m1, &m2) != 2)
        throw cli::UsageError("--patch '" + a.get("patch") + "': expected M1xM2, e.g. 10x10");
    if (m1 < 1 || m2 < 1 || m1 > 64 || m2 > 64) throw cli::UsageError("--patch: sizes must be 1..64");

    // Channels and tau per channel.
    std::vector<char> names;
    for (const auto& c : split(a.get("channels", "Y,U,V"), ',')) {
        if (c.size() != 1 || (c[0] != 'Y' && c[0] != 'U' && c[0] != 'V'))
            throw cli::UsageError("--channels: '" + c + "' is not Y, U or V");
        for (char n : names)
            if (n == c[0]) throw cli::UsageError("--channels: " + c + " given twice");
        names.push_back(c[0]);
    }
    std::vector<uint32_t> taus;
    for (const auto& t : split(a.need("tau"), ',')) {
        const long long v = cli::Args::parse_int("tau", t);
        if (v < 1) throw cli::UsageError("--tau " + t + ": must be >= 1");
        taus.push_back(uint32_t(v));
    }
    if (taus.size() == 1) taus.assign(names.size(), taus[0]);
    if (taus.size() != names.size())
        throw cli::UsageError("--tau: give one value or one per channel (" + std::to_string(names.size()) + ")");

    // Sources: all must share the light and view samples (one data point shape).
    std::vector<SourcesTrainingSet::Input> in;
    Shape shape;
    std::vector<std::pair<uint32_t, uint32_t>> all_points;
    for (size_t i = 0; i < inputs.size(); ++i) {
        SourcesTrainingSet::Input x;
        try {
            x.src = io::open_source(inputs[i]);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btfz train: --input %s: %s\n", inputs[i].c_str(), e.what());
            return cli::kIo;
        }
        if (!x.src->has_rgb()) {
            std::fprintf(stderr, "btfz train: --input %s: has no RGB values to train on\n", inputs[i].c_str());
            return cli::kInvalid;
        }
        const Shape s{m1, m2, uint32_t(x.src->lights().size()), uint32_t(x.src->views().size())};
        if (i == 0) shape = s;
        if (s != shape) {
            std::fprintf(stderr, "btfz train: --input %s: %u lights x %u views, but %s has %u x %u\n", inputs[i].c_str(),
                         s.nL, s.nV, inputs[0].c_str(), shape.nL, shape.nV);
            return cli::kInvalid;
        }
        in.push_back(std::move(x));
    }
    for (size_t k = 0; k < names.size(); ++k)
        if (taus[k] > shape.size()) {
            std::fprintf(stderr, "btfz train: --tau %u for channel %c exceeds the data point size %llu (%ux%ux%ux%u)\n",
                         taus[k], names[k], (unsigned long long)shape.size(), shape.m1, shape.m2, shape.nL, shape.nV);
            return cli::kInvalid;
        }
    if (shape.size() >= (1u << 24)) {
        std::fprintf(stderr, "btfz train: data point size %llu is not below 2^24 (--patch too large)\n",
                     (unsigned long long)shape.size());
        return cli::kInvalid;
    }

    // Canonical parameters: a checkpoint only resumes the same run.
    std::ostringstream pj;
    pj << "{\"inputs\":[";
    for (size_t i = 0; i < inputs.size(); ++i) pj << (i ? "," : "") << "\"" << cli::json_escape(inputs[i]) << "\"";
    pj << "],\"dicts\":" << base.K << ",\"tau\":[";
    for (size_t i = 0; i < taus.size(); ++i) pj << (i ? "," : "") << taus[i];
    pj << "],\"epsilon\":" << base.epsilon << ",\"channels\":\"" << std::string(names.begin(), names.end())
       << "\",\"seed\":" << base.seed << ",\"max_points\":" << max_points << ",\"patch\":[" << m1 << "," << m2
       << "],\"batch\":" << base.batch << ",\"max_iterations\":" << base.max_iterations
       << ",\"max_rounds\":" << base.max_rounds << ",\"dict_tol\":" << base.dict_tol
       << ",\"binary_tol\":" << base.binary_tol << "}";
    const std::string params_json = pj.str();

    engine::TrainCheckpoint ck;
    ck.params_json = params_json;
    if (a.has("resume")) {
        try {
            ck = engine::read_train_checkpoint(a.get("resume"));
        } catch (const std::exception& e) {
            std::fprintf(stderr, "btfz train: --resume: %s\n", e.what());
            return cli::kIo;
        }
        if (ck.params_json != params_json) {
            std::fprintf(stderr, "btfz train: --resume %s: the checkpoint was made with other parameters:\n  %s\n"
                                 "this command has:\n  %s\n", a.get("resume").c_str(), ck.params_json.c_str(),
                         params_json.c_str());
            return cli::kInvalid;
        }
    }
    const std::string ckpt_path = a.get("checkpoint", a.has("resume") ? a.get("resume") : out + ".ckpt");

    // Statistics and the patch list (evenly spaced subset with --max-points).
    for (uint32_t i = 0; i < in.size(); ++i) {
        std::fprintf(stderr, "statistics of %s ...\n", in[i].src->describe().c_str());
        in[i].pre = io::compute_statistics(*in[i].src, io::PreprocessOptions{});
        in[i].stream = std::make_unique<io::PatchStream>(*in[i].src, in[i].pre, m1, m2);
        for (uint32_t p = 0; p < in[i].stream->patch_count(); ++p) all_points.push_back({i, p});
    }
    std::vector<std::pair<uint32_t, uint32_t>> points = all_points;
    if (max_points > 0 && uint64_t(max_points) < all_points.size()) {
        points.clear();
        for (uint64_t i = 0; i < uint64_t(max_points); ++i) points.push_back(all_points[i * all_points.size() / max_points]);
    }

    engine::Context ctx(a.get("device"));
    auto backend = engine::make_vulkan_train_backend(ctx);
    std::fprintf(stderr, "training on %zu patches (%ux%ux%ux%u) from %zu input(s), K = %u, device %s\n",
                 points.size(), shape.m1, shape.m2, shape.nL, shape.nV, in.size(), base.K, ctx.info().name.c_str());

    g_stop = false;
    std::signal(SIGINT, on_sigint);
    const bool tty = isatty(2);
    EnsembleSet set;
    std::ostringstream tj;
    tj << "{\"writer\":\"btfz train\",\"parameters\":" << params_json << ",\"points\":" << points.size()
       << ",\"device\":\"" << cli::json_escape(ctx.info().name) << "\",\"channels\":[";
    for (size_t c = 0; c < names.size(); ++c) {
        engine::TrainParams p = base;
        p.tau = taus[c];
        const int channel = names[c] == 'Y' ? 0 : names[c] == 'U' ? 1 : 2;
        SourcesTrainingSet data(in, points, shape, channel, uint64_t(a.get_int("cache-mb", 1024)) << 20);
        engine::TrainState st;
        if (c < ck.states.size()) {
            st = ck.states[c];
        } else {
            st = engine::initial_train_state(shape, p);
            ck.channel_names.push_back(names[c]);
            ck.states.push_back(st);
            engine::write_train_checkpoint(ckpt_path, ck);
        }
        engine::TrainHooks hooks;
        hooks.stop = &g_stop;
        double last_print = 0;
        const auto t0 = std::chrono::steady_clock::now();
        hooks.progress = [&](const engine::TrainProgress& pr) {
            const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            // A terminal gets a live line 4 times a second; a log one line per iteration or per 10 s.
            if (now - last_print < (tty ? 0.25 : 10.0) && pr.points_done < pr.points_total) return;
            last_print = now;
            std::fprintf(stderr, "%s[%c] round %u beta %.4g iter %u  %llu/%llu pts  err %.4g  M-binary %.3g  %.2f pts/s  left %s (iteration)%s",
                         tty ? "\r\033[K" : "", names[c], pr.round, pr.beta, pr.iteration,
                         (unsigned long long)pr.points_done, (unsigned long long)pr.points_total, pr.mean_error,
                         pr.binary, pr.points_per_s, hms(pr.seconds_left).c_str(), tty ? "" : "\n");
            std::fflush(stderr);
        };
        hooks.checkpoint = [&](const engine::TrainState& s) {
            ck.states[c] = s;
            engine::write_train_checkpoint(ckpt_path, ck);
        };
        const bool finished = engine::train(data, p, *backend, st, hooks);
        if (tty) std::fprintf(stderr, "\n");
        if (!finished) {
            std::fprintf(stderr, "interrupted: checkpoint %s holds the last completed iteration; continue with\n"
                                 "  btfz train ... --resume %s\n", ckpt_path.c_str(), ckpt_path.c_str());
            return 130;
        }
        std::fprintf(stderr, "[%c] done: %zu rounds, final beta %g, %.1f s\n", names[c], st.rounds.size(), st.beta,
                     st.seconds);
        EnsembleChannel ec;
        ec.name = names[c];
        ec.tau = p.tau;
        ec.epsilon = p.epsilon;
        ec.ensemble = st.ensemble;
        set.channels.push_back(std::move(ec));
        tj << (c ? "," : "") << "{\"name\":\"" << names[c] << "\",\"training\":" << engine::train_state_json(p, st) << "}";
    }
    std::signal(SIGINT, SIG_DFL);
    tj << "]}";
    set.training_json = tj.str();
    write_ensemble(out, set);
    if (!a.has("checkpoint")) std::remove(ckpt_path.c_str());
    std::fprintf(stderr, "wrote %s\n", out.c_str());
    return 0;
}

int bench_train(const Argv& argv) {
    cli::Args a(argv, {"json", "help"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "tau", "points"});
    if (a.has("help")) {
        std::printf("btfz bench train [--shape 10x10x151x151] [--dicts 8] [--tau 64] [--points 2] [--device SEL] [--json]\n"
                    "Seconds per training point per iteration of Algorithm 1 on the device (soft memberships:\n"
                    "every dictionary updates from every point, the first rounds' cost; and binary memberships,\n"
                    "the last rounds'), the FLOPs that implies, its ratio to the engine's GEMM GFLOP/s, and the\n"
                    "projected time per iteration for the published setting (2880 points, K = 8).\n");
        return 0;
    }
    Shape s;
    const std::string shs = a.get("shape", "10x10x151x151");
    if (std::sscanf(shs.c_str(), "%ux%ux%ux%u", &s.m1, &s.m2, &s.nL, &s.nV) != 4 || s.size() == 0)
        throw cli::UsageError("--shape '" + shs + "': expected M1xM2xNLxNV");
    engine::TrainParams p;
    p.K = uint32_t(a.get_int("dicts", 8));
    p.tau = uint32_t(a.get_int("tau", 64));
    const uint32_t P = uint32_t(a.get_int("points", 2));
    if (p.K < 1 || p.K > 255) throw cli::UsageError("--dicts must be 1..255");
    if (p.tau < 1 || p.tau > s.size()) throw cli::UsageError("--tau must be 1..N");
    if (P < 1) throw cli::UsageError("--points must be >= 1");
    p.batch = P;
    engine::Context ctx(a.get("device"));
    auto be = engine::make_vulkan_train_backend(ctx);
    const Ensemble e = engine::random_orthonormal_ensemble(p.K, s, 1);
    be->set_ensemble(e);
    const uint64_t N = s.size();
    std::vector<float> X(uint64_t(P) * N);
    engine::Rng rng(3);
    for (auto& v : X) v = float(rng.normal());
    auto time_it = [&](double beta) {
        engine::TrainAccum acc;
        acc.reset(e);
        const auto t0 = std::chrono::steady_clock::now();
        be->accumulate(X.data(), P, p, beta, acc);
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / P;
    };
    time_it(1e-30);  // warm-up: pipelines, buffers
    // beta ~ 0: M = 1/K, every pair contributes (first rounds); beta huge: one pair per point.
    const double soft = time_it(1e-30), hard = time_it(1e30);
    // Flops per point as the fused Vulkan path does them (train_vulkan.cpp): per dictionary
    // B34 = X x3 x4 (2 N (nL + nV)), S = B34 x1 x2 and A12 = X x1 x2 (2 N (m1 + m2) each), and per
    // contributing pair the tau fibres 2 tau (2 m1 m2 + 2 nL nV) (line 16). Selection and the
    // host's Z sums are not counted. The unfused count (projection + 4 partial projections per
    // pair) would be K 2 N sum_n + pairs (2 N sum_n + fibres).
    const double sum_n = s.m1 + s.m2 + s.nL + s.nV;
    const double per_dict = 2.0 * N * (sum_n + s.m1 + s.m2);
    const double fib = 2.0 * p.tau * (2.0 * s.m1 * s.m2 + 2.0 * s.nL * s.nV);
    const double f_soft = p.K * (per_dict + fib), f_hard = p.K * per_dict + fib;
    const double gemm = engine::gemm_gflops(ctx);
    const double g_soft = f_soft / soft / 1e9, g_hard = f_hard / hard / 1e9;
    const double pub_points = 2880, pub_hours = 54;
    const double proj_soft_h = soft * pub_points / 3600, proj_hard_h = hard * pub_points / 3600;
    if (a.has("json")) {
        std::printf("{\"device\": \"%s\", \"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"tau\": %u, \"points\": %u, "
                    "\"seconds_per_point_iteration_soft\": %.6g, \"seconds_per_point_iteration_binary\": %.6g, "
                    "\"flops_per_point_iteration_soft\": %.6g, \"flops_per_point_iteration_binary\": %.6g, "
                    "\"gflops_soft\": %.4f, \"gflops_binary\": %.4f, \"gemm_gflops\": %.4f, "
                    "\"ratio_soft\": %.4f, \"ratio_binary\": %.4f, "
                    "\"projected_hours_per_iteration_2880_soft\": %.4f, "
                    "\"projected_hours_per_iteration_2880_binary\": %.4f, \"published_hours\": %.1f}\n",
                    cli::json_escape(ctx.info().name).c_str(), s.m1, s.m2, s.nL, s.nV, p.K, p.tau, P, soft, hard,
                    f_soft, f_hard, g_soft, g_hard, gemm, g_soft / gemm, g_hard / gemm, proj_soft_h, proj_hard_h,
                    pub_hours);
    } else {
        std::printf("device            %s (%s)\nshape             %ux%ux%ux%u, K = %u, tau = %u, %u point(s)\n",
                    ctx.info().name.c_str(), ctx.info().type.c_str(), s.m1, s.m2, s.nL, s.nV, p.K, p.tau, P);
        std::printf("soft M            %.4g s per point per iteration, %.4g GFLOP -> %.3f GFLOP/s\n", soft, f_soft / 1e9, g_soft);
        std::printf("binary M          %.4g s per point per iteration, %.4g GFLOP -> %.3f GFLOP/s\n", hard, f_hard / 1e9, g_hard);
        std::printf("gemm ceiling      %.3f GFLOP/s; ratio soft %.2f, binary %.2f\n", gemm, g_soft / gemm, g_hard / gemm);
        std::printf("2880 points, K=8  %.2f h per iteration (soft), %.2f h (binary); published: %.0f h per channel\n"
                    "                  (iterations of the published run are not recorded; %.0f soft iterations fit in %.0f h)\n",
                    proj_soft_h, proj_hard_h, pub_hours, pub_hours / proj_soft_h, pub_hours);
    }
    return 0;
}

}  // namespace btfz::cmd
