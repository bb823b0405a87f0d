// btfz bench train: the cost of one training iteration on the device (native and Vulkan), under
// mpirun the per-rank rates and the communication of a published-setting iteration; --published:
// our training against the published ensemble on carpet07 U/V (bench/train_published.md).
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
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

engine::ErrorScale parse_error_scale(const cli::Args& a, engine::ErrorScale dflt) {
    return a.has("error-scale") ? pipeline::parse_error_scale("error_scale", a.get("error-scale")) : dflt;
}
const char* error_scale_flag(engine::ErrorScale s) { return s == engine::ErrorScale::per_element ? "per-element" : "total"; }

}  // namespace


namespace {

const char kPublishedHelp[] =
    "btfz bench train --published DIR [--channel U] [--points 16] [--held-out 8] [--max-iterations 8]\n"
    "                 [--max-rounds 3] [--total-iterations 8] [--seed 1] [--error-scale total|per-element]\n"
    "                 [--device SEL] [--json]\n"
    "Quality of Algorithm 1 on the published data: DIR is the SparseBTF release folder (dictionaries/\n"
    "DictEnsOrth4D<C>.bin, carpet07/Coeffs_BTF_carpet07_1e-05_<C>.bin; C = U or V, tau = 64). Patches of\n"
    "carpet07 are rebuilt from the published coefficients (S x1 U1 .. x4 U4, published dictionary of\n"
    "their membership). 2 max(points, held-out) evenly spaced patches are taken; the even positions\n"
    "give --points training patches, the odd ones --held-out evaluation patches. btfz trains K = 8 and\n"
    "K = 1 (tau 64, seed S; caps per round, rounds, and in total), then each ensemble encodes the\n"
    "held-out patches by Algorithm 2 (tau 64, no early stop, Gram errors; trained and random\n"
    "dictionaries rounded to fp16 first, as a file stores them): the published K = 8, trained K = 8,\n"
    "trained K = 1 and a random orthonormal K = 8. SNR = 10 log10(||X||^2 / ||X - X~||^2) over all\n"
    "held-out patches, X~ decoded from the kept coefficients with fp16 values; mean error per element.\n"
    "Bias: the rebuilt patches are exactly 64-sparse in the published ensemble (which was trained on\n"
    "2880 patches, possibly these), so it is exact on them up to fp16 rounding; btfz sees only --points.\n"
    "Cost on a 2-core CPU Vulkan device (lavapipe): ~5-6 s per point per K = 8 training iteration,\n"
    "~3 s per point per K = 8 encode; the defaults took 10-15 minutes there (bench/train_published.md).\n"
    "--error-scale as for btfz train (default per-element).\n";

Ensemble fp16_rounded(Ensemble e) {
    for (auto& m : e.mode)
        for (auto& v : m) v = half_to_float(float_to_half(v));
    return e;
}

struct PublishedEval {
    double signal = 0, error = 0, encoder_error = 0;  // sums of squares over the points
    std::vector<uint64_t> histogram;                  // memberships chosen
    double seconds = 0;
};

// Algorithm 2 (tau, no early stop) on `count` points of X, then the exact error of the decoded
// points (kept coefficients with fp16 values, dictionary of the chosen membership).
PublishedEval evaluate_published(engine::Kernels& k, const Ensemble& e, ErrorModel em, uint32_t tau,
                                 const std::vector<float>& X, uint32_t count) {
    const auto t0 = std::chrono::steady_clock::now();
    const uint64_t N = e.shape.size();
    PublishedEval r;
    r.histogram.assign(e.K, 0);
    k.set_ensemble(e);
    engine::EncodeParams ep;
    ep.tau = tau;
    ep.epsilon = 1e-5f;
    ep.early_stop = false;
    ep.error_model = em;
    std::vector<float> S(N), Y(N);
    for (uint32_t p = 0; p < count; ++p) {
        const float* x = X.data() + uint64_t(p) * N;
        engine::PointCode code;
        k.encode(x, 1, ep, &code);
        std::fill(S.begin(), S.end(), 0.f);
        for (size_t c = 0; c < code.locations.size(); ++c)
            S[code.locations[c]] = half_to_float(float_to_half(code.values[c]));
        k.reconstruct(S.data(), &code.membership, 1, Y.data());
        for (uint64_t i = 0; i < N; ++i) {
            r.signal += double(x[i]) * x[i];
            r.error += (double(x[i]) - Y[i]) * (double(x[i]) - Y[i]);
        }
        r.encoder_error += code.error * double(N);
        r.histogram[code.membership] += 1;
    }
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

double snr_db(double signal, double error) { return error > 0 ? 10 * std::log10(signal / error) : INFINITY; }

std::string json_num(double v) {
    if (!std::isfinite(v)) return "null";
    char b[40];
    std::snprintf(b, sizeof b, "%.6g", v);
    return b;
}
template <class T>
std::string json_arr(const std::vector<T>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + json_num(double(v[i]));
    return s + "]";
}

int bench_train_published(const cli::Args& a) {
    const auto t_start = std::chrono::steady_clock::now();
    const std::string dir = a.get("published");
    const std::string ch = a.get("channel", "U");
    if (ch != "U" && ch != "V") throw cli::UsageError("--channel '" + ch + "': the release has U and V (tau 64)");
    const long long P = a.get_int("points", 16), H = a.get_int("held-out", 8);
    if (P < 1 || H < 1 || P > 800 || H > 800) throw cli::UsageError("--points and --held-out must be 1..800");
    engine::TrainParams base;
    base.tau = 64;
    base.seed = uint64_t(a.get_int("seed", 1));
    base.error_scale = parse_error_scale(a, base.error_scale);
    base.max_iterations = uint32_t(a.get_int("max-iterations", 8));
    base.max_rounds = uint32_t(a.get_int("max-rounds", 3));
    const long long total_cap = a.get_int("total-iterations", 8);
    base.batch = 4;
    if (base.max_iterations < 1 || base.max_rounds < 1 || total_cap < 1)
        throw cli::UsageError("--max-iterations, --max-rounds and --total-iterations must be >= 1");
    const std::string dict_file = dir + "/dictionaries/DictEnsOrth4D" + ch + ".bin";
    const std::string coef_file = dir + "/carpet07/Coeffs_BTF_carpet07_1e-05_" + ch + ".bin";
    struct stat st_;
    for (const std::string& f : {dir, dict_file, coef_file})
        if (::stat(f.c_str(), &st_) != 0) {
            std::fprintf(stderr, "btfz bench train: --published %s: %s not found (the SparseBTF release folder is needed: "
                                 "dictionaries/DictEnsOrth4D%s.bin and carpet07/Coeffs_BTF_carpet07_1e-05_%s.bin)\n",
                         dir.c_str(), f.c_str(), ch.c_str(), ch.c_str());
            return cli::kIo;
        }
    SparseChannel pub;
    try {
        pub.name = ch[0];
        pub.tau = 64;
        pub.epsilon = 1e-5f;
        pub.error_model = ErrorModel::Gram;
        pub.encoded_with_fp16 = true;
        pub.ensemble = io::read_release_dictionaries(dict_file, 8);
        io::ReleaseCoefficients rc = io::read_release_coefficients(coef_file, 8, 1600);
        if (rc.shape != pub.ensemble.shape) throw std::runtime_error(coef_file + ": dims differ from the dictionaries' shape");
        pub.membership = std::move(rc.membership);
        pub.counts = std::move(rc.counts);
        pub.locations = std::move(rc.locations);
        pub.values = std::move(rc.values);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "btfz bench train: %s\n", e.what());
        return cli::kIo;
    }
    const Shape s = pub.ensemble.shape;
    const uint64_t N = s.size();
    const uint32_t patches = uint32_t(pub.counts.size());

    // Patches: C = 2 max(P, H) evenly spaced; even positions train, odd positions held out.
    const uint32_t half_c = uint32_t(std::max(P, H)), C = 2 * half_c;
    std::vector<uint32_t> cand(C), train_idx, held_idx;
    for (uint32_t i = 0; i < C; ++i) cand[i] = uint32_t(uint64_t(i) * patches / C);
    for (uint32_t i = 0; i < uint32_t(P); ++i) train_idx.push_back(cand[2 * (uint64_t(i) * half_c / P)]);
    for (uint32_t i = 0; i < uint32_t(H); ++i) held_idx.push_back(cand[2 * (uint64_t(i) * half_c / H) + 1]);
    std::vector<uint64_t> pub_train_hist(8, 0), pub_held_hist(8, 0);
    for (uint32_t p : train_idx) pub_train_hist[pub.membership[p]] += 1;
    for (uint32_t p : held_idx) pub_held_hist[pub.membership[p]] += 1;

    engine::Backend dev(a.get("device"));
    const bool json = a.has("json");
    std::fprintf(stderr, "published %s of carpet07 on %s: rebuilding %lld training + %lld held-out patches ...\n",
                 ch.c_str(), dev.name().c_str(), P, H);
    std::vector<float> Xtrain(uint64_t(P) * N), Xheld(uint64_t(H) * N);
    {
        engine::SparseChannelTrainingSet tr(pub, s, dev.make_kernels(), train_idx);
        tr.read(0, uint32_t(P), Xtrain.data());
        engine::SparseChannelTrainingSet he(pub, s, dev.make_kernels(), held_idx);
        he.read(0, uint32_t(H), Xheld.data());
    }
    const double t_rebuild = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

    engine::MemoryTrainingSet data(s, Xtrain);
    auto backend = dev.make_train_backend();
    struct Trained {
        engine::TrainState st;
        bool finished = false;   // Algorithm 1 ended (tolerances or its caps), not the total cap
        bool converged = false;  // ... by its tolerances: dictionaries settled and M binary
        uint32_t iterations = 0;
        double mean_error = NAN;  // training-set mean error per element at the last iteration
    };
    auto train_k = [&](uint32_t K) {
        engine::TrainParams p = base;
        p.K = K;
        Trained t;
        t.st = engine::initial_train_state(s, p);
        std::atomic<bool> stop{false};
        engine::TrainHooks hooks;
        hooks.stop = &stop;
        hooks.checkpoint = [&](const engine::TrainState& st) {
            t.iterations += 1;
            // The round holding this iteration (a new, empty one is open when that round ended).
            const auto& r = st.iteration == 0 && st.rounds.size() > 1 && !st.done ? st.rounds[st.rounds.size() - 2]
                                                                                  : st.rounds.back();
            std::fprintf(stderr, "  [K=%u] iteration %u (round %u, beta %.4g): mean error %.4g, M-binary %.3g, "
                                 "dict change %.3g, %.0f s\n", K, t.iterations, st.round, r.beta,
                         r.mean_error.empty() ? 0.0 : r.mean_error.back(), r.binary,
                         r.dict_change.empty() ? 0.0 : r.dict_change.back(), st.seconds);
            if (t.iterations >= uint64_t(total_cap)) stop = true;
        };
        std::fprintf(stderr, "training K = %u on %lld patches ...\n", K, P);
        t.finished = engine::train(data, p, *backend, t.st, hooks);
        for (const auto& r : t.st.rounds)
            if (!r.dict_change.empty()) {
                t.converged = r.dict_change.back() < p.dict_tol && r.binary < p.binary_tol;
                t.mean_error = r.mean_error.back();
            }
        return t;
    };
    const Trained t8 = train_k(8), t1 = train_k(1);

    auto kernels = dev.make_kernels();
    std::fprintf(stderr, "encoding %lld held-out patches with 4 ensembles ...\n", H);
    const PublishedEval e_pub = evaluate_published(*kernels, pub.ensemble, ErrorModel::Gram, 64, Xheld, uint32_t(H));
    const Ensemble tr8 = fp16_rounded(t8.st.ensemble), tr1 = fp16_rounded(t1.st.ensemble);
    const PublishedEval e_tr8 = evaluate_published(*kernels, tr8, ErrorModel::Gram, 64, Xheld, uint32_t(H));
    const PublishedEval e_tr1 = evaluate_published(*kernels, tr1, ErrorModel::Gram, 64, Xheld, uint32_t(H));
    const Ensemble rnd = fp16_rounded(engine::random_orthonormal_ensemble(8, s, base.seed + 1000));
    const PublishedEval e_rnd = evaluate_published(*kernels, rnd, ErrorModel::Gram, 64, Xheld, uint32_t(H));
    std::fprintf(stderr, "encoding the %lld training patches with the trained K = 8 ...\n", P);
    const PublishedEval e_tr8_train = evaluate_published(*kernels, tr8, ErrorModel::Gram, 64, Xtrain, uint32_t(P));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

    const double denom = double(H) * N;
    struct Row {
        const char* key;
        const char* label;
        uint32_t K;
        const PublishedEval* e;
    };
    const Row rows[] = {{"published", "published (fp16)", 8, &e_pub},
                        {"trained", "btfz trained (fp16)", 8, &e_tr8},
                        {"trained_k1", "btfz trained (fp16)", 1, &e_tr1},
                        {"random", "random orthonormal", 8, &e_rnd}};
    if (json) {
        std::printf("{\"device\": \"%s\", \"material\": \"carpet07\", \"channel\": \"%s\", \"shape\": [%u, %u, %u, %u], "
                    "\"tau\": 64, \"train_points\": %lld, \"held_out_points\": %lld, \"train_patches\": %s, "
                    "\"held_out_patches\": %s, \"seed\": %llu, \"max_iterations\": %u, \"max_rounds\": %u, "
                    "\"total_iterations_cap\": %lld, \"error_scale\": \"%s\", \"error_model\": \"gram, dictionaries fp16\", "
                    "\"held_out_mean_square\": %s",
                    cli::json_escape(dev.name()).c_str(), ch.c_str(), s.m1, s.m2, s.nL, s.nV, P, H,
                    json_arr(train_idx).c_str(), json_arr(held_idx).c_str(), (unsigned long long)base.seed,
                    base.max_iterations, base.max_rounds, total_cap, engine::error_scale_name(base.error_scale),
                    json_num(e_pub.signal / denom).c_str());
        for (const Row& r : rows)
            std::printf(", \"%s_snr_db\": %s, \"%s_encoder_snr_db\": %s, \"%s_mean_error\": %s, "
                        "\"%s_held_out_membership\": %s, \"%s_encode_seconds\": %s",
                        r.key, json_num(snr_db(r.e->signal, r.e->error)).c_str(), r.key,
                        json_num(snr_db(r.e->signal, r.e->encoder_error)).c_str(), r.key,
                        json_num(r.e->error / denom).c_str(), r.key, json_arr(r.e->histogram).c_str(), r.key,
                        json_num(r.e->seconds).c_str());
        std::printf(", \"trained_train_snr_db\": %s, \"published_train_membership\": %s, "
                    "\"published_held_out_published_membership\": %s",
                    json_num(snr_db(e_tr8_train.signal, e_tr8_train.error)).c_str(), json_arr(pub_train_hist).c_str(),
                    json_arr(pub_held_hist).c_str());
        for (const Trained* t : {&t8, &t1})
            std::printf(", \"%s\": {\"finished\": %s, \"iterations\": %u, \"rounds\": %zu, \"final_beta\": %s, "
                        "\"converged\": %s, \"seconds\": %s, \"membership_histogram\": %s, \"final_mean_error\": %s}",
                        t == &t8 ? "training_k8" : "training_k1", t->finished ? "true" : "false", t->iterations,
                        t->st.rounds.size(), json_num(t->st.beta).c_str(), t->converged ? "true" : "false",
                        json_num(t->st.seconds).c_str(),
                        json_arr(t->st.hard).c_str(),
                        json_num(t->mean_error).c_str());
        std::printf(", \"rebuild_seconds\": %s, \"seconds\": %s}\n", json_num(t_rebuild).c_str(), json_num(seconds).c_str());
    }
    {
        // The table: on stdout, or on stderr beside --json's one line.
        FILE* tf = json ? stderr : stdout;
        std::fprintf(tf, "published-data comparison: carpet07 %s, %ux%ux%ux%u, tau 64, device %s\n", ch.c_str(), s.m1, s.m2,
                    s.nL, s.nV, dev.name().c_str());
        std::fprintf(tf, "%lld training patches, %lld held-out patches (rebuilt from the published coefficients), "
                    "held-out mean square %.4g\n", P, H, e_pub.signal / denom);
        std::fprintf(tf, "%-22s %3s %10s %13s %16s  %s\n", "ensemble", "K", "SNR dB", "encoder dB", "mean err/elem",
                    "held-out membership");
        for (const Row& r : rows) {
            std::string hist;
            for (size_t k = 0; k < r.e->histogram.size(); ++k) hist += (k ? " " : "") + std::to_string(r.e->histogram[k]);
            std::fprintf(tf, "%-22s %3u %10.3f %13.3f %16.4g  %s\n", r.label, r.K, snr_db(r.e->signal, r.e->error),
                        snr_db(r.e->signal, r.e->encoder_error), r.e->error / denom, hist.c_str());
        }
        std::fprintf(tf, "btfz trained K = 8 on its own training patches: %.3f dB\n",
                    snr_db(e_tr8_train.signal, e_tr8_train.error));
        for (const Trained* t : {&t8, &t1})
            std::fprintf(tf, "training K = %u: %u iterations in %zu round(s), final beta %g, %s, %.0f s\n",
                        t == &t8 ? 8u : 1u, t->iterations, t->st.rounds.size(), t->st.beta,
                        t->converged ? "converged" : "stopped at a cap", t->st.seconds);
        std::fprintf(tf, "caps: %u iterations per round, %u rounds, %lld in total; seed %llu; error scale %s\n",
                    base.max_iterations, base.max_rounds, total_cap, (unsigned long long)base.seed,
                    error_scale_flag(base.error_scale));
        std::fprintf(tf, "bias: the patches are exactly 64-sparse in the published ensemble, which is therefore exact on\n"
                    "them up to fp16 rounding; btfz saw only the %lld training patches.\n", P);
        std::fprintf(tf, "total %.0f s (rebuilding %.0f s)\n", seconds, t_rebuild);
    }
    return 0;
}

}  // namespace

namespace {

// The MPI part of bench train (issue 12): per-rank throughput, the communication of one iteration
// of the published setting at this job's size, and a projection over N devices.
struct MpiBench {
    int ranks = 1;
    bool mpi = false;
    std::vector<double> soft_pps, binary_pps;  // points per second, per rank (native backend)
    uint64_t blocks = 0, points_per_block = 0, z_doubles = 0, block_bytes = 0;
    double comm_seconds = 0;       // per iteration, the slowest rank, best of the repeats
    double merge_seconds = 0;      // rank 0 adding the blocks in order (part of comm_seconds)
    uint64_t root_received = 0;  // bytes per iteration at rank 0
    double network_gbs = 1.25;
    double soft_seconds = 0, binary_seconds = 0;  // rank 0's per-point cost (the projection's)
};

MpiBench bench_mpi(const Shape& s, const engine::TrainParams& p, const engine::TrainBench& native, double network_gbs,
                   uint32_t repeats) {
    if (!(network_gbs > 0)) throw cli::UsageError("--network-gbs must be > 0");
    if (repeats < 1) throw cli::UsageError("--comm-repeats must be >= 1");
    const pipeline::mpi::World w = pipeline::mpi::world();
    MpiBench m;
    m.ranks = w.size;
    m.mpi = w.active;
    m.network_gbs = network_gbs;
    m.soft_seconds = native.soft_seconds;
    m.binary_seconds = native.binary_seconds;
    m.soft_pps = pipeline::mpi::gather(1.0 / native.soft_seconds);
    m.binary_pps = pipeline::mpi::gather(1.0 / native.binary_seconds);
    // One iteration of the published setting: 2880 points, batch 16 (btfz train's default).
    const uint32_t batch = 16;
    m.blocks = engine::train_block_count(2880, batch);
    m.points_per_block = uint64_t(batch) * engine::kTrainBlockBatches;
    const Ensemble e = engine::random_orthonormal_ensemble(p.K, s, 1);
    engine::TrainAccum proto;
    proto.reset(e);
    for (const auto& z : proto.Z) m.z_doubles += z.size();
    m.block_bytes = 8 * (m.z_doubles + 6 + 3 * uint64_t(p.K));
    auto dist = pipeline::mpi::make_train_distribution();
    const auto range = dist ? dist->blocks(m.blocks) : std::pair<uint64_t, uint64_t>{0, m.blocks};
    std::vector<engine::TrainAccum> mine(range.second - range.first, proto);
    for (size_t b = 0; b < mine.size(); ++b)
        for (auto& z : mine[b].Z)
            for (size_t i = 0; i < z.size(); ++i) z[i] = double((i + b) % 97) * 1e-3;
    double best = 1e300;
    for (uint32_t r = 0; r < repeats; ++r) {
        pipeline::mpi::barrier();
        const auto t0 = std::chrono::steady_clock::now();
        engine::TrainAccum sum = proto;
        if (dist) dist->combine(mine, m.blocks, sum);
        else
            for (const auto& b : mine) sum.add(b);
        const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const auto all = pipeline::mpi::gather(t);
        double worst = 0;
        for (double v : all) worst = std::max(worst, v);
        best = std::min(best, worst);
    }
    m.comm_seconds = best;
    {
        // Rank 0's share of that: adding the blocks in order (memory-bound, no network).
        std::vector<engine::TrainAccum> all(size_t(std::min<uint64_t>(m.blocks, 8)), proto);
        engine::TrainAccum sum = proto;
        const auto t0 = std::chrono::steady_clock::now();
        for (const auto& b : all) sum.add(b);
        m.merge_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() *
                          double(m.blocks) / double(all.size());
    }
    // Rank 0 receives every block but its own (the sum goes back to each other rank).
    m.root_received = w.size > 1 ? (m.blocks - (range.second - range.first)) * m.block_bytes : 0;
    return m;
}

// Projected hours of one published iteration on n devices of the measured per-point cost: the
// slowest rank's blocks, plus the gather of the other ranks' blocks and the broadcast of the sum
// over the network at network_gbs, plus rank 0 adding the blocks.
double projected_hours(const MpiBench& m, double seconds_per_point, uint64_t n) {
    const uint64_t per_rank = (m.blocks + n - 1) / n;
    const double compute = double(per_rank * m.points_per_block) * seconds_per_point;
    const double bytes = n > 1 ? double(m.blocks - m.blocks / n) * m.block_bytes + double(n - 1) * m.block_bytes : 0;
    return (compute + bytes / (m.network_gbs * 1e9) + m.merge_seconds) / 3600;
}

void print_mpi(const MpiBench& m, bool json, double pub_hours) {
    const uint64_t ns[] = {1, 2, 4, 8, 16, 45};
    const auto list = [](const std::vector<double>& v) {
        std::string o = "[";
        for (size_t i = 0; i < v.size(); ++i) o += (i ? ", " : "") + json_num(v[i]);
        return o + "]";
    };
    if (json) {
        std::printf(", \"mpi\": {\"built\": %s, \"active\": %s, \"ranks\": %d, "
                    "\"points_per_second_per_rank_soft\": %s, \"points_per_second_per_rank_binary\": %s, "
                    "\"published_blocks\": %llu, \"points_per_block\": %llu, \"z_doubles_per_channel\": %llu, "
                    "\"z_bytes_per_channel\": %llu, \"block_message_bytes\": %llu, "
                    "\"comm_seconds_per_iteration\": %s, \"merge_seconds_per_iteration\": %s, "
                    "\"root_bytes_received_per_iteration\": %llu, \"network_gbs\": %s, \"projection\": [",
                    pipeline::mpi::built() ? "true" : "false", m.mpi ? "true" : "false", m.ranks,
                    list(m.soft_pps).c_str(), list(m.binary_pps).c_str(), (unsigned long long)m.blocks,
                    (unsigned long long)m.points_per_block, (unsigned long long)m.z_doubles,
                    (unsigned long long)(8 * m.z_doubles), (unsigned long long)m.block_bytes,
                    json_num(m.comm_seconds).c_str(), json_num(m.merge_seconds).c_str(),
                    (unsigned long long)m.root_received, json_num(m.network_gbs).c_str());
        for (size_t i = 0; i < sizeof ns / sizeof ns[0]; ++i)
            std::printf("%s{\"devices\": %llu, \"hours_per_iteration_soft\": %s, \"hours_per_iteration_binary\": %s, "
                        "\"soft_iterations_in_published_hours\": %s}",
                        i ? ", " : "", (unsigned long long)ns[i], json_num(projected_hours(m, m.soft_seconds, ns[i])).c_str(),
                        json_num(projected_hours(m, m.binary_seconds, ns[i])).c_str(),
                        json_num(pub_hours / projected_hours(m, m.soft_seconds, ns[i])).c_str());
        std::printf("], \"published_hours\": %s, \"projection_note\": \"one iteration of 2880 points of this shape, "
                    "N devices of the per-point cost measured here (native CPU, rank 0), the block traffic at network_gbs; "
                    "the published ensembles took 23 to 54 hours per channel\"}",
                    json_num(pub_hours).c_str());
        return;
    }
    std::printf("MPI               %s, %d rank(s)%s\n", pipeline::mpi::built() ? "built" : "not built", m.ranks,
                m.mpi ? "" : " (not under mpirun)");
    for (size_t r = 0; r < m.soft_pps.size(); ++r)
        std::printf("  rank %zu          %.4g points/s (soft), %.4g (binary)\n", r, m.soft_pps[r], m.binary_pps[r]);
    std::printf("  per iteration   %llu blocks of %llu points; Z %llu doubles (%.3g MB) per channel; %.4g s communication "
                "(%.4g s adding the blocks on rank 0)\n",
                (unsigned long long)m.blocks, (unsigned long long)m.points_per_block, (unsigned long long)m.z_doubles,
                8e-6 * double(m.z_doubles), m.comm_seconds, m.merge_seconds);
    for (uint64_t n : ns)
        std::printf("  %3llu devices     %.3f h per iteration (soft), %.3f h (binary); %.1f soft iterations in the published %.0f h\n",
                    (unsigned long long)n, projected_hours(m, m.soft_seconds, n), projected_hours(m, m.binary_seconds, n),
                    pub_hours / projected_hours(m, m.soft_seconds, n), pub_hours);
}

int bench_train_rank(const Argv& argv) {
    cli::Args a(argv, {"json", "help", "no-vulkan"});
    a.allow_only({"json", "help", "device", "shape", "dicts", "tau", "points", "published", "channel", "held-out",
                  "max-iterations", "max-rounds", "total-iterations", "seed", "error-scale", "no-vulkan",
                  "network-gbs", "comm-repeats"});
    if (a.has("published")) {
        if (a.has("help")) {
            std::printf("%s", kPublishedHelp);
            return 0;
        }
        for (const char* o : {"shape", "dicts", "tau"})
            if (a.has(o)) throw cli::UsageError(std::string("--") + o + " does not apply with --published (10x10x151x151, K 8, tau 64)");
        return bench_train_published(a);
    }
    for (const char* o : {"channel", "held-out", "max-iterations", "max-rounds", "total-iterations", "seed", "error-scale"})
        if (a.has(o)) throw cli::UsageError(std::string("--") + o + " needs --published DIR");
    if (a.has("help")) {
        std::printf("btfz bench train [--shape 10x10x151x151] [--dicts 8] [--tau 64] [--points 2] [--device SEL]\n"
                    "                 [--no-vulkan] [--json]\n"
                    "Seconds per training point per iteration of Algorithm 1 on the native CPU backend and on a\n"
                    "Vulkan device (--device SEL, default 0; --no-vulkan skips it), in one run (soft memberships:\n"
                    "every dictionary updates from every point, the first rounds' cost; and binary memberships,\n"
                    "the last rounds'), the FLOPs that implies, its ratio to that backend's GEMM ceiling, and the\n"
                    "projected time per iteration for the published setting (2880 points, K = 8).\n"
                    "Under mpirun -np N every rank measures at once (sharing the machine), and the \"mpi\" part\n"
                    "reports the points per second of each rank, the communication of one published-setting\n"
                    "iteration (2880 points in 45 blocks of 4 x 16: the block accumulators gathered to rank 0,\n"
                    "summed in order, the sum broadcast; best of --comm-repeats 3) and the projected hours per\n"
                    "iteration over N devices of the measured per-point cost, with the traffic at --network-gbs\n"
                    "GB/s (default 1.25, 10 GbE). Give --tau 885 for the Y channel's published tau.\n"
                    "btfz bench train --published DIR ...: our training against the published ensemble on\n"
                    "the released carpet07 U/V data (see btfz bench train --published DIR --help).\n");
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
    BenchTargets t = bench_targets(a);
    struct Row {
        std::string name;
        engine::TrainBench b;
        double gemm = 0;
    };
    std::vector<Row> rows;
    {
        auto be = engine::make_native_train_backend();
        rows.push_back({engine::native_description(), engine::bench_train(*be, s, p, P), engine::native_gemm_gflops()});
    }
    if (t.vulkan) {
        auto be = engine::make_vulkan_train_backend(*t.vulkan);
        rows.push_back({t.vulkan->info().name + " (" + t.vulkan->info().type + ", Vulkan)",
                        engine::bench_train(*be, s, p, P), engine::gemm_gflops(*t.vulkan)});
    }
    const double pub_points = 2880, pub_hours = 54;
    const bool json = a.has("json");
    const MpiBench mb = bench_mpi(s, p, rows[0].b, a.has("network-gbs") ? pipeline::parse_number("network_gbs", a.get("network-gbs")) : 1.25,
                                  uint32_t(a.get_int("comm-repeats", 3)));
    if (pipeline::mpi::world().rank != 0) return 0;  // rank 0 prints for the job
    if (json) std::printf("{\"shape\": [%u, %u, %u, %u], \"dicts\": %u, \"tau\": %u, \"points\": %u", s.m1, s.m2, s.nL, s.nV, p.K, p.tau, P);
    else std::printf("shape             %ux%ux%ux%u, K = %u, tau = %u, %u point(s)\n", s.m1, s.m2, s.nL, s.nV, p.K, p.tau, P);
    for (size_t i = 0; i < rows.size(); ++i) {
        const Row& r = rows[i];
        const double soft = r.b.soft_seconds, hard = r.b.binary_seconds;
        const double g_soft = r.b.soft_flops / soft / 1e9, g_hard = r.b.binary_flops / hard / 1e9;
        const double proj_soft_h = soft * pub_points / 3600, proj_hard_h = hard * pub_points / 3600;
        if (json) {
            std::printf(", \"%s\": {\"device\": \"%s\", "
                        "\"seconds_per_point_iteration_soft\": %.6g, \"seconds_per_point_iteration_binary\": %.6g, "
                        "\"flops_per_point_iteration_soft\": %.6g, \"flops_per_point_iteration_binary\": %.6g, "
                        "\"gflops_soft\": %.4f, \"gflops_binary\": %.4f, \"gemm_gflops\": %.4f, "
                        "\"ratio_soft\": %.4f, \"ratio_binary\": %.4f, "
                        "\"projected_hours_per_iteration_2880_soft\": %.4f, "
                        "\"projected_hours_per_iteration_2880_binary\": %.4f, \"published_hours\": %.1f}",
                        i ? "vulkan" : "native", cli::json_escape(r.name).c_str(), soft, hard, r.b.soft_flops,
                        r.b.binary_flops, g_soft, g_hard, r.gemm, g_soft / r.gemm, g_hard / r.gemm, proj_soft_h,
                        proj_hard_h, pub_hours);
        } else {
            std::printf("%s\n", r.name.c_str());
            std::printf("  soft M          %.4g s per point per iteration, %.4g GFLOP -> %.3f GFLOP/s\n", soft, r.b.soft_flops / 1e9, g_soft);
            std::printf("  binary M        %.4g s per point per iteration, %.4g GFLOP -> %.3f GFLOP/s\n", hard, r.b.binary_flops / 1e9, g_hard);
            std::printf("  ceiling         %.3f GFLOP/s; ratio soft %.2f, binary %.2f\n", r.gemm, g_soft / r.gemm, g_hard / r.gemm);
            std::printf("  2880 points     %.3f h per iteration (soft), %.3f h (binary); published: %.0f h per channel\n"
                        "                  (%.0f soft iterations fit in %.0f h)\n",
                        proj_soft_h, proj_hard_h, pub_hours, pub_hours / proj_soft_h, pub_hours);
        }
    }
    if (rows.size() > 1) {
        const double sp = rows[1].b.soft_seconds / rows[0].b.soft_seconds, bp = rows[1].b.binary_seconds / rows[0].b.binary_seconds;
        if (json) std::printf(", \"native_speedup_soft\": %.3f, \"native_speedup_binary\": %.3f", sp, bp);
        else std::printf("native vs vulkan  %.1fx faster (soft), %.1fx (binary)\n", sp, bp);
    }
    print_mpi(mb, json, pub_hours);
    if (json) std::printf("}\n");
    return 0;
}

}  // namespace

int bench_train(const Argv& argv) { return run_as_rank("bench train", [&] { return bench_train_rank(argv); }); }

}  // namespace btfz::cmd
