// btfz train: Algorithm 1 (dictionary-ensemble training) over patches streamed from any sources,
// with a live progress line, a checkpoint after every iteration (Ctrl-C safe), --resume, and an
// ensemble-only .btfz as output. btfz bench train: cost of one training iteration on the device.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/bench.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/engine/kernels.hpp"
#include "btfz/engine/native.hpp"
#include "btfz/engine/train.hpp"
#include "btfz/format.hpp"
#include "btfz/half.hpp"
#include "btfz/json_text.hpp"
#include "btfz/io/btfz_source.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "btfz/io/sparsebtf_release.hpp"
#include "btfz/pipeline/distributed.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "mpi_guard.hpp"

namespace btfz::cmd {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_sigint(int) {
    g_stop = true;
    std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}
extern "C" void on_sigusr1(int) { g_stop = true; }


std::string hms(double s) {
    if (!(s >= 0) || s > 1e8) return "--:--:--";
    char b[32];
    const long t = long(s + 0.5);
    std::snprintf(b, sizeof b, "%02ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
    return b;
}

const char* kTrainHelp =
    "btfz train --input SRC [--input SRC ...] --dicts K --tau T --epsilon E --out ensemble.btfz\n"
    "           [--channels Y,U,V] [--seed S] [--max-points N] [--patch 10x10] [--batch 16]\n"
    "           [--max-iterations 30] [--max-rounds 24] [--dict-tol 1e-4] [--binary-tol 1e-6]\n"
    "           [--checkpoint FILE] [--resume FILE] [--cache-mb 1024] [--device SEL]\n"
    "           [--error-scale total|per-element] [--beta-start auto|B] [--beta-scale 1] [--perturb 0.02]\n"
    "           [--joint-rank R[,R,R]] [--no-log] [--no-yuv] [--no-normalize] [--chroma yuv|ratio] [--quiet] [--json]\n"
    "Trains K 4D dictionaries per channel (SparseBTF Algorithm 1: deterministic annealing, beta\n"
    "doubling each round; soft memberships; orthogonal Procrustes updates) on the patches of all\n"
    "inputs, and writes an ensemble-only .btfz for `btfz compress --ensemble`.\n"
    "--beta-start auto (default) derives the first beta from the data: beta-scale / (mean error of\n"
    "the initial dictionaries), so the schedule is in units of the data's own error whatever the\n"
    "patch size or sampling; rounds go on until M is binary (--binary-tol) or --max-rounds.\n"
    "--perturb: at each new round every dictionary moves by about this much (orthonormal again):\n"
    "the symmetry breaking that lets identical warm dictionaries split as beta rises (0: off).\n"
    "The training JSON (btfz info) records the beta of each split and the membership histogram.\n"
    "--joint-rank R (1..nL*nV): joint angular dictionaries (spec 6.9): U1, U2 and one (nL nV) x R\n"
    "basis over the light-view pairs instead of separate light and view matrices; it starts from the\n"
    "top R eigenvectors of the pair-mode Gram of the training patches. One value for every channel or\n"
    "one per channel like --tau, 0 keeping that channel separable (e.g. 128,0,0: Y joint, U and V\n"
    "separable). Trains on either backend, as separable channels do; --tau is at most m1*m2*R there.\n"
    "--tau takes one value or one per channel (e.g. 885,64,64). --max-points takes an evenly spaced\n"
    "subset of all patches. A checkpoint (default OUT.ckpt) is written after every iteration; Ctrl-C\n"
    "stops at the last completed iteration, and --resume FILE continues to the same result.\n"
    "A .btfz input without RGB (e.g. from `btfz import-sparsebtf`, U and V only) trains on its stored\n"
    "channels: each patch is rebuilt from its coefficients and dictionary, in the file's normalised\n"
    "space; --channels then defaults to the channels every such input holds.\n"
    "--error-scale: the error e_ik in the memberships M = softmax_k(-beta e_ik) and the objective:\n"
    "total = ||X - X~||^2 of the point (Algorithm 1 line 11 as written), per-element = that / N\n"
    "(N = m1 m2 nL nV), i.e. the same schedule at beta / N. Default: per-element, which departs\n"
    "from line 11 as written: at 10x10x151x151 total errors are 1e5-1e6 and beta 0.02 makes M binary\n"
    "at once (K - 1 dictionaries never train). carpet07 held-out SNR, K=8 / K=1, 8 iterations\n"
    "(bench/train_published.md): total U 28.6 / 32.4 dB, V 28.9 / 32.6; per-element U 32.7 / 32.4,\n"
    "V 34.8 / 32.6 (there M was still uniform: reaching the split takes ~15-20 doublings).\n"
    "Under mpirun (-np N) the training points are split over the ranks in fixed blocks and the\n"
    "sums are combined in block order: the ensemble is bit-identical for every N (README, Many\n"
    "machines). Rank 0 reads the statistics, writes the checkpoints and the output. --device\n"
    "local-rank gives each rank of a machine its own Vulkan device (A,B,..: one selector per local rank).\n";

int train_rank(const Argv& argv) {
    cli::Args a(argv, {"help", "no-log", "no-yuv", "no-normalize", "quiet", "json"});
    a.allow_only({"help", "input", "dicts", "tau", "epsilon", "out", "channels", "seed", "max-points", "patch",
                  "batch", "max-iterations", "max-rounds", "dict-tol", "binary-tol", "checkpoint", "resume",
                  "cache-mb", "device", "error-scale", "beta-start", "beta-scale", "perturb", "joint-rank", "no-log",
                  "no-yuv", "no-normalize", "chroma", "quiet", "json"});
    const bool json = a.has("json"), quiet = a.has("quiet") || json;
    if (a.has("help")) {
        std::printf("%s", kTrainHelp);
        return 0;
    }
    pipeline::TrainParams p;
    p.inputs = a.all("input");
    if (p.inputs.empty()) throw cli::UsageError("no --input given (at least one source is needed)");
    const std::string out = a.need("out");
    const auto int_flag = [&](const char* flag, const char* name, long long dflt, long long lo) {
        const long long v = a.has(flag) ? pipeline::parse_int(name, a.get(flag)) : dflt;
        if (v < lo) throw cli::UsageError(std::string("--") + flag + " must be >= " + std::to_string(lo));
        return v;
    };
    const auto num_flag = [&](const char* flag, const char* name, double dflt) {
        return a.has(flag) ? pipeline::parse_number(name, a.get(flag)) : dflt;
    };
    p.dicts = uint32_t(std::min<long long>(int_flag("dicts", "dicts", 8, 0), 1 << 30));
    p.tau = pipeline::parse_taus("tau", a.need("tau"), pipeline::split(a.need("tau"), ',').size());
    p.epsilon = num_flag("epsilon", "epsilon", p.epsilon);
    p.channels = a.get("channels");
    p.seed = uint64_t(int_flag("seed", "seed", 1, 0));
    p.max_points = uint64_t(int_flag("max-points", "max_points", 0, 0));
    if (a.has("patch")) p.patch = pipeline::parse_pair("patch", a.get("patch"), pipeline::kPatchMax);
    p.batch = uint32_t(std::min<long long>(int_flag("batch", "batch", 16, 1), 1 << 30));
    p.max_iterations = uint32_t(std::min<long long>(int_flag("max-iterations", "max_iterations", p.max_iterations, 1), 1 << 30));
    p.max_rounds = uint32_t(std::min<long long>(int_flag("max-rounds", "max_rounds", p.max_rounds, 1), 1 << 30));
    p.dict_tol = num_flag("dict-tol", "dict_tol", p.dict_tol);
    p.binary_tol = num_flag("binary-tol", "binary_tol", p.binary_tol);
    p.error_scale = a.has("error-scale") ? pipeline::parse_error_scale("error_scale", a.get("error-scale")) : p.error_scale;
    const std::string bs = a.get("beta-start", "auto");
    p.beta_start = bs == "auto" ? 0.0 : pipeline::parse_number("beta_start", bs);
    if (bs != "auto" && !(p.beta_start > 0)) throw cli::UsageError("--beta-start must be 'auto' or a number > 0");
    p.beta_scale = num_flag("beta-scale", "beta_scale", p.beta_scale);
    p.perturb = num_flag("perturb", "perturb", p.perturb);
    // One value for every channel or one per channel, like --tau (0: that channel separable).
    if (a.has("joint-rank")) p.joint_rank = pipeline::parse_joint_ranks("joint_rank", a.get("joint-rank"), 0);
    p.log = !a.has("no-log");
    p.yuv = !a.has("no-yuv");
    p.normalize = !a.has("no-normalize");
    const std::string chroma = a.get("chroma", "yuv");
    if (chroma != "yuv" && chroma != "ratio") throw cli::UsageError("--chroma '" + chroma + "': expected yuv or ratio");
    p.ratio_chroma = chroma == "ratio";
    p.cache_mb = uint64_t(int_flag("cache-mb", "cache_mb", 1024, 0));
    p.checkpoint = a.get("checkpoint");
    p.resume = a.get("resume");
    p.device = a.get("device");
    p.validate();

    pipeline::TrainHooks hooks;
    hooks.note = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
    g_stop = false;
    hooks.stop = &g_stop;
    const bool tty = isatty(2);
    double last_print = 0;
    char last_channel = 0;
    auto t0 = std::chrono::steady_clock::now();
    // The channels still to come after the running one (for the whole run's time left).
    const std::string names = p.channels.empty() ? std::string() : pipeline::parse_channels("channels", p.channels);
    hooks.progress = [&](char ch, const engine::TrainProgress& pr) {
        if (ch != last_channel) {
            if (last_channel && tty && !quiet) std::fprintf(stderr, "\n");
            last_channel = ch;
            t0 = std::chrono::steady_clock::now();
            last_print = 0;
        }
        const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        // A terminal gets a live line 4 times a second; a log one line per iteration or per 10 s.
        if (now - last_print < (tty ? 0.25 : 10.0) && pr.points_done < pr.points_total) return;
        last_print = now;
        if (quiet) return;
        // The whole run at most: the iterations still allowed by the caps in this channel and in
        // the channels after it, at this iteration's rate (rounds usually end before the cap).
        const double per_iter = pr.points_per_s > 0 ? double(pr.points_total) / pr.points_per_s : 0;
        const double iters_here = double(p.max_rounds - std::min(p.max_rounds, pr.round)) * p.max_iterations +
                                  double(p.max_iterations - std::min(p.max_iterations, pr.iteration));
        const size_t pos = names.find(ch);
        const double after = pos == std::string::npos ? 0 : double(names.size() - 1 - pos);
        const double run_left = pr.seconds_left + per_iter * (iters_here + after * p.max_rounds * p.max_iterations);
        std::fprintf(stderr, "%s[%c] round %u beta %.4g iter %u  %llu/%llu pts  err %.4g  M-binary %.3g  %.2f pts/s  left %s (iteration), at most %s (run)%s",
                     tty ? "\r\033[K" : "", ch, pr.round, pr.beta, pr.iteration, (unsigned long long)pr.points_done,
                     (unsigned long long)pr.points_total, pr.mean_error, pr.binary, pr.points_per_s,
                     hms(pr.seconds_left).c_str(), hms(run_left).c_str(), tty ? "" : "\n");
        std::fflush(stderr);
    };
    std::signal(SIGINT, on_sigint);
    // Under mpirun, Ctrl-C ends the job at once (mpirun kills the ranks; the checkpoint holds the last
    // iteration); mpirun forwards SIGUSR1 to every rank, which stop together at the next iteration.
    std::signal(SIGUSR1, on_sigusr1);
    const pipeline::TrainReport r = pipeline::train(p, out, hooks);
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGUSR1, SIG_DFL);
    if (tty && !quiet && last_channel) std::fprintf(stderr, "\n");
    if (!r.finished) {
        if (pipeline::mpi::world().rank != 0) return 130;
        if (json) std::fputs(r.json().c_str(), stdout);
        std::fprintf(stderr, "interrupted: checkpoint %s holds the last completed iteration; continue with\n"
                             "  btfz train ... --resume %s\n", r.checkpoint.c_str(), r.checkpoint.c_str());
        return 130;
    }
    if (!quiet && pipeline::mpi::world().rank == 0)
        for (const auto& c : r.channels)
            std::fprintf(stderr, "[%c] done: %u rounds, final beta %g, %.1f s\n", c.name, c.rounds, c.beta, c.seconds);
    if (pipeline::mpi::world().rank == 0) {
        if (json) std::fputs(r.json().c_str(), stdout);
        std::fprintf(stderr, "wrote %s\n", out.c_str());
    }
    return 0;
}

}  // namespace

int train(const Argv& argv) { return run_as_rank("train", [&] { return train_rank(argv); }); }

int merge_ensembles(const Argv& argv) {
    cli::Args a(argv, {"help", "json"});
    a.allow_only({"help", "json", "out"});
    if (a.has("help")) {
        std::printf(
            "btfz merge-ensembles A.btfz B.btfz [...] --out C.btfz [--json]\n"
            "One ensemble with the dictionaries of all the inputs, in order (K adds up, at most 256): e.g.\n"
            "ensembles trained per class of material, so that compress picks, per patch, the dictionary\n"
            "that codes it best among all of them (SparseBTF Algorithm 2). The inputs must agree in\n"
            "channels, shape, kind and joint rank, and in the working space they were trained in; tau\n"
            "and epsilon per channel are the first input's. The training metadata records every input's.\n");
        return 0;
    }
    const std::string out = a.need("out");
    if (a.positional().size() < 2) throw cli::UsageError("expected two or more ensemble files to merge (see --help)");
    for (const std::string& f : a.positional())
        if (!std::filesystem::exists(f)) throw IoError(f + ": no such file");
    pipeline::MergeReport r;
    try {
        r = pipeline::merge_ensembles(a.positional(), out);
    } catch (const pipeline::ParamError& e) {
        throw cli::UsageError(e.what());
    }
    std::string parts;
    for (size_t i = 0; i < r.parts.size(); ++i) parts += (i ? " + " : "") + std::to_string(r.parts[i]);
    if (a.has("json")) {
        std::string o = "{\"out\": " + json::str(out) + ", \"K\": " + std::to_string(r.K) +
                        ", \"channels\": " + std::to_string(r.channels) + ", \"parts\": [";
        for (size_t i = 0; i < r.parts.size(); ++i) o += (i ? ", " : "") + std::to_string(r.parts[i]);
        std::printf("%s]}\n", o.c_str());
    } else {
        std::printf("wrote %s: K = %u (%s) in %u channels\n", out.c_str(), r.K, parts.c_str(), r.channels);
    }
    return 0;
}

}  // namespace btfz::cmd
