// btfz compress: source -> pre-processing -> patch batches -> engine (Algorithm 2) -> .btfz writer.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include <unistd.h>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/budget.hpp"
#include "btfz/engine/compress.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/io/default_ensemble.hpp"
#include "btfz/format.hpp"
#include "btfz/io/atomic_file.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

bool quiet_flag(const cli::Args& a) { return a.has("quiet"); }

std::string pre_name(const io::PreprocessOptions& o) {
    return std::string(o.log ? " log" : " linear (no log)") + (o.yuv ? ", YUV" : ", RGB") +
           (o.normalize ? ", normalised" : ", not normalised");
}

const char* kHelp =
    "btfz compress SRC --out FILE.btfz [options]\n"
    "  SRC                  a Bonn .btf file, an image folder, or synth:PRESET[,size=N][,sampling=S][,seed=S]\n"
    "  --ensemble FILE      dictionaries from an ensemble .btfz (btfz train). Without it, the shipped\n"
    "                       default ensemble for the source's shape when there is one (btfz compress\n"
    "                       prints which; data/ensembles/), else --dicts K random ones. The data are\n"
    "                       pre-processed as the ensemble's training was (e.g. no log)\n"
    "  --no-default-ensemble  random dictionaries even where a default ensemble exists\n"
    "  --stream-encoding layered|plain  coefficient streams as magnitude layers of sorted deltas in\n"
    "                       byte planes (default; a v1.1 file, spec 6.8: about 30% fewer bytes per\n"
    "                       coefficient) or as v1.0 plain streams (for v1.0 readers)\n"
    "                       (also implied by --dicts or --seed); without an ensemble: --dicts K\n"
    "                       random orthonormal dictionaries (an untrained baseline)\n"
    "  --dicts K            dictionaries per channel without --ensemble (default 8)\n"
    "  --seed S             seed of the random dictionaries (default 1)\n"
    "  --tau Y,U,V          coefficients per patch and channel, one value for all (default 885,64,64,\n"
    "                       capped at the data-point size)\n"
    "  --budget-latents N   instead of --tau: a file of at most N fp16 latents per texel, i.e.\n"
    "                       N * 2 * width * height bytes in all (N > 0, may be fractional)\n"
    "  --budget-bytes B     instead of --tau: a file of at most B bytes in all\n"
    "                       A budget counts the whole file, dictionaries included when embedded. Each\n"
    "                       patch and channel is encoded once at --budget-tau-max, then the counts are\n"
    "                       chosen globally (largest weighted s^2 first over all patches and channels)\n"
    "                       and searched with the real, zstd-compressed file size, never above the budget\n"
    "  --budget-space S     the space whose squared error the allocation minimises: log-rgb (default;\n"
    "                       channel weights = squared norms of the YUV -> RGB columns, 3,4.285,1.636, or\n"
    "                       1,1,1 with --no-yuv), normalised (1,1,1), or linear-rgb (per patch and channel:\n"
    "                       the patch mean of std^2 sum_k (rgb_k + log_epsilon)^2 M_kc^2; one more pass)\n"
    "  --budget-weights Y,U,V  explicit squared-error weight per channel instead of --budget-space\n"
    "  --budget-tau-max T   candidates per patch and channel (default: 6x the budget's mean count per\n"
    "                       patch and channel, at least 16, at most the data-point size and 65535)\n"
    "  --link-ensemble      with --ensemble: the file names the ensemble file (spec section 6.4) instead of\n"
    "                       embedding its dictionaries; readers look for it in the output's folder\n"
    "  --epsilon E          error threshold per element in the normalised space (default 1e-5)\n"
    "  --channels Y,U,V     channels to encode (default all)\n"
    "  --patch AxB          patch size in texels (default 10x10)\n"
    "  --batch N            patches per device batch (default: as many as fit 64 MiB)\n"
    "  --no-log --no-yuv --no-normalize   switch pre-processing steps off\n"
    "  --no-early-stop      always keep tau coefficients\n"
    "  --tile AxB           spatial tile of the streams, in patches (default 8x8)\n"
    "  --reference          run the plain C++ reference kernels instead of Vulkan\n"
    "  --device SEL         Vulkan device (index or name substring; default $BTFZ_DEVICE or best)\n"
    "  --json               the report as JSON on stdout\n"
    "  --quiet              no progress line\n"
    "Report: per channel the coefficients kept and the error per element in the normalised space (SNR =\n"
    "mean energy / mean error); with a budget, the error of the decoded file (fp16 values and dictionaries)\n"
    "over the texels inside the image, the file size, bytes and latents per texel, and the size with the\n"
    "dictionaries in a shared ensemble file (counted once for many materials) and embedded.\n";

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) out.push_back(item);
    return out;
}

void parse_pair(const std::string& flag, const std::string& v, uint32_t& a, uint32_t& b) {
    unsigned x = 0, y = 0;
    char extra;
    if (std::sscanf(v.c_str(), "%ux%u%c", &x, &y, &extra) != 2 || x == 0 || y == 0 || x > 4096 || y > 4096)
        throw cli::UsageError("--" + flag + " '" + v + "': expected AxB with positive integers");
    a = x;
    b = y;
}

std::string num(double v) {
    if (!std::isfinite(v)) return "null";  // JSON has no infinity or NaN
    char b[32];
    std::snprintf(b, sizeof b, "%.6g", v);
    return b;
}

double snr_db(const engine::ChannelQuality& q) {
    return 10 * std::log10(q.mean_energy / std::max(q.mean_error, 1e-300));
}

// --budget-latents / --budget-bytes -> bytes (0: no budget). Refuses zero, negative, non-numeric,
// non-finite values and both flags at once, and a budget together with --tau.
uint64_t parse_budget(const cli::Args& a, uint64_t texels) {
    const bool lat = a.has("budget-latents"), byt = a.has("budget-bytes");
    if (lat && byt) throw cli::UsageError("--budget-latents and --budget-bytes are exclusive: give one budget");
    if (!lat && !byt) return 0;
    if (a.has("tau"))
        throw cli::UsageError(std::string("--tau and --budget-") + (lat ? "latents" : "bytes") +
                              " are exclusive: a budget chooses the coefficient counts itself");
    if (lat) {
        const double n = cli::Args::parse_double("budget-latents", a.get("budget-latents"));
        if (!(n > 0) || !std::isfinite(n))
            throw cli::UsageError("--budget-latents " + a.get("budget-latents") + " must be a finite number > 0");
        const double bytes = std::floor(n * 2.0 * double(texels));
        if (bytes < 1 || bytes > 9e18)
            throw cli::UsageError("--budget-latents " + a.get("budget-latents") + " gives " + num(bytes) +
                                  " bytes for " + std::to_string(texels) + " texels");
        return uint64_t(bytes);
    }
    const long long b = cli::Args::parse_int("budget-bytes", a.get("budget-bytes"));
    if (b <= 0) throw cli::UsageError("--budget-bytes " + a.get("budget-bytes") + " must be > 0");
    return uint64_t(b);
}

// Removes a scratch file when it goes out of scope.
struct ScratchFile {
    std::string path;
    ~ScratchFile() {
        if (!path.empty()) {
            std::error_code ec;
            std::filesystem::remove(path, ec);
        }
    }
};

}  // namespace

int compress(const Argv& argv) {
    cli::Args a(argv, {"help", "no-log", "no-yuv", "no-normalize", "no-early-stop", "reference", "quiet", "json",
                       "no-default-ensemble",
                       "link-ensemble"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "ensemble", "dicts", "seed", "tau", "epsilon", "channels", "patch", "batch",
                  "no-log", "no-yuv", "no-normalize", "no-early-stop", "tile", "reference", "device", "quiet",
                  "json", "budget-latents", "budget-bytes", "budget-weights", "budget-tau-max", "budget-space",
                  "link-ensemble", "stream-encoding", "no-default-ensemble"});
    if (a.positional().size() != 1) throw cli::UsageError("expected one source (see --help)");
    const std::string out_path = a.need("out");
    uint32_t m1 = 10, m2 = 10, tx = 8, ty = 8;
    if (a.has("patch")) parse_pair("patch", a.get("patch"), m1, m2);
    if (a.has("tile")) parse_pair("tile", a.get("tile"), tx, ty);
    const double eps = a.get_double("epsilon", 1e-5);
    if (!(eps >= 0) || !std::isfinite(eps)) throw cli::UsageError("--epsilon " + a.get("epsilon") + " must be >= 0");
    const bool budgeted = a.has("budget-latents") || a.has("budget-bytes");
    if (!budgeted)
        for (const char* f : {"budget-weights", "budget-tau-max", "budget-space"})
            if (a.has(f)) throw cli::UsageError(std::string("--") + f + " needs --budget-latents or --budget-bytes");
    const std::string stream_encoding = a.get("stream-encoding", "layered");
    if (stream_encoding != "layered" && stream_encoding != "plain")
        throw cli::UsageError("--stream-encoding '" + stream_encoding + "': expected layered (v1.1) or plain (v1.0)");
    const bool link = a.has("link-ensemble");
    if (link && !a.has("ensemble")) throw cli::UsageError("--link-ensemble needs --ensemble FILE (the file to name)");

    std::vector<char> names;
    for (const auto& c : split(a.get("channels", "Y,U,V"), ',')) {
        if (c.size() != 1 || std::string("YUV").find(c[0]) == std::string::npos)
            throw cli::UsageError("--channels: '" + c + "' is not one of Y, U, V");
        if (std::find(names.begin(), names.end(), c[0]) != names.end())
            throw cli::UsageError("--channels: " + c + " is given twice");
        names.push_back(c[0]);
    }
    if (names.empty()) throw cli::UsageError("--channels is empty");
    if (a.has("ensemble"))
        for (const char* f : {"dicts", "seed"})
            if (a.has(f)) throw cli::UsageError(std::string("--") + f + " applies to random dictionaries; it conflicts with --ensemble");
    std::vector<long long> taus = {885, 64, 64};
    if (a.has("tau")) {
        const auto t = split(a.get("tau"), ',');
        if (t.size() == 1) taus = {cli::Args::parse_int("tau", t[0]), cli::Args::parse_int("tau", t[0]),
                                   cli::Args::parse_int("tau", t[0])};
        else if (t.size() == 3) taus = {cli::Args::parse_int("tau", t[0]), cli::Args::parse_int("tau", t[1]),
                                        cli::Args::parse_int("tau", t[2])};
        else throw cli::UsageError("--tau '" + a.get("tau") + "': expected one value or Y,U,V");
        for (long long t : taus)
            if (t < 1 || t > 65535) throw cli::UsageError("--tau " + std::to_string(t) + " must be 1..65535");
    }
    std::array<double, 3> weights{};
    const bool own_weights = a.has("budget-weights");
    if (own_weights) {
        const auto w = split(a.get("budget-weights"), ',');
        if (w.size() != 3) throw cli::UsageError("--budget-weights '" + a.get("budget-weights") + "': expected Y,U,V");
        for (int i = 0; i < 3; ++i) {
            weights[i] = cli::Args::parse_double("budget-weights", w[i]);
            if (!(weights[i] > 0) || !std::isfinite(weights[i]))
                throw cli::UsageError("--budget-weights: '" + w[i] + "' must be a finite number > 0");
        }
    }
    const std::string space = a.get("budget-space", own_weights ? "custom" : "log-rgb");
    if (a.has("budget-space")) {
        if (own_weights) throw cli::UsageError("--budget-space and --budget-weights are exclusive: give one");
        if (space != "log-rgb" && space != "normalised" && space != "linear-rgb")
            throw cli::UsageError("--budget-space '" + space + "': expected log-rgb, normalised or linear-rgb");
    }
    long long tau_max_flag = 0;
    if (a.has("budget-tau-max")) {
        tau_max_flag = a.get_int("budget-tau-max", 0);
        if (tau_max_flag < 1 || tau_max_flag > 65535)
            throw cli::UsageError("--budget-tau-max " + a.get("budget-tau-max") + " must be 1..65535");
    }

    const auto t0 = std::chrono::steady_clock::now();
    auto src = io::open_source(a.positional()[0]);
    const uint64_t texels = uint64_t(src->width()) * src->height();
    const uint64_t budget = parse_budget(a, texels);
    io::PreprocessOptions po;
    po.log = !a.has("no-log");
    po.yuv = !a.has("no-yuv");
    po.normalize = !a.has("no-normalize");
    const bool pre_given = a.has("no-log") || a.has("no-yuv") || a.has("no-normalize");
    // Which ensemble: --ensemble, else the shipped default for this shape (data/ensembles/) unless
    // --dicts/--seed ask for random dictionaries or --no-default-ensemble. An ensemble's training
    // records its pre-processing; the data must be in the same space for its dictionaries to fit.
    std::string ens_path = a.get("ensemble");
    const Shape probe{m1, m2, uint32_t(src->lights().size()), uint32_t(src->views().size())};
    if (ens_path.empty() && !a.has("dicts") && !a.has("seed") && !a.has("no-default-ensemble")) {
        if (auto d = io::find_default_ensemble(probe)) {
            if (!pre_given || (d->pre.log == po.log && d->pre.yuv == po.yuv && d->pre.normalize == po.normalize)) {
                ens_path = d->path;
                if (!quiet_flag(a))
                    std::fprintf(stderr, "btfz compress: default ensemble %s (%s)\n", d->path.c_str(), d->description.c_str());
            } else if (!quiet_flag(a)) {
                std::fprintf(stderr, "btfz compress: the default ensemble for %ux%ux%ux%u was trained with other "
                             "pre-processing; using random dictionaries\n", probe.m1, probe.m2, probe.nL, probe.nV);
            }
        }
    }
    EnsembleSet ens;
    const bool from_file = !ens_path.empty();
    if (from_file) {
        ens = read_ensemble(ens_path);
        if (const auto ep = io::ensemble_preprocess(ens.training_json)) {
            const bool same = ep->log == po.log && ep->yuv == po.yuv && ep->normalize == po.normalize;
            if (!same && pre_given)
                throw cli::UsageError(ens_path + " was trained with" + pre_name(*ep) + "; this command asks for" +
                                      pre_name(po) + " (drop the --no-* options to follow the ensemble)");
            po.log = ep->log;
            po.yuv = ep->yuv;
            po.normalize = ep->normalize;
        }
    }
    const uint64_t patches = uint64_t((src->width() + m1 - 1) / m1) * ((src->height() + m2 - 1) / m2);
    // The writer takes the whole material, so its coefficient streams live in memory until the file
    // is written: refuse sizes whose worst case (every patch at tau) would not fit comfortably, before
    // any pass over the source. (A budget bounds its own pool further down.)
    if (!budgeted) {
        const uint64_t n = uint64_t(m1) * m2 * src->lights().size() * src->views().size();
        uint64_t worst = 0;
        for (char nm : names)
            worst += patches * (uint64_t(std::min<long long>(taus[std::string("YUV").find(nm)], (long long)n)) * 6 + 3);
        if (worst > (uint64_t(8) << 30) || patches > 0xffffffffull)
            throw std::invalid_argument(src->describe() + ": " + std::to_string(patches) + " patches need up to " +
                                        std::to_string(worst >> 20) +
                                        " MiB of coefficients, beyond the writer's 8 GiB in-memory limit; "
                                        "compress regions separately or lower --tau");
    }
    if (patches > 0xffffffffull) throw std::invalid_argument(src->describe() + ": more than 2^32 patches");
    const bool quiet = a.has("quiet");
    const bool json = a.has("json");
    if (!quiet) std::fprintf(stderr, "btfz compress: %s, statistics pass...\n", src->describe().c_str());
    const Preprocess pre = io::compute_statistics(*src, po);
    io::PatchStream stream(*src, pre, m1, m2);
    const Shape shape = stream.shape();
    const uint64_t N = shape.size();
    if (N >= (uint64_t(1) << 24))
        throw std::invalid_argument("data point size m1*m2*nL*nV = " + std::to_string(N) +
                                    " must be < 2^24 (3-byte locations); use a smaller --patch");
    std::vector<std::array<double, 3>> patch_weights;
    if (budgeted && !own_weights) {
        if (space == "normalised") {
            weights = {1, 1, 1};
        } else if (space == "linear-rgb") {
            // Reported as the mean over patches; the allocation uses each patch's own.
            if (!quiet) std::fprintf(stderr, "  linear-RGB weights pass...\n");
            patch_weights = engine::linear_rgb_patch_weights(*src, pre, m1, m2);
            weights = {0, 0, 0};
            for (const auto& w : patch_weights)
                for (int c = 0; c < 3; ++c) weights[c] += w[c] / double(patch_weights.size());
        } else {
            weights = engine::log_rgb_channel_weights(pre);
        }
    }

    // Dictionaries: from an ensemble file (fp16 as stored: errors by the Gram model) or random.
    std::vector<engine::ChannelPlan> plan;
    const uint32_t K = uint32_t(a.get_int("dicts", 8));
    if (!from_file && (K < 1 || K > 255)) throw cli::UsageError("--dicts " + a.get("dicts") + " must be 1..255");
    const uint64_t seed = uint64_t(a.get_int("seed", 1));
    uint32_t ensemble_K = 0;
    for (char nm : names) {
        engine::ChannelPlan cp;
        cp.name = nm;
        cp.slot = uint32_t(std::string("YUV").find(nm));
        if (from_file) {
            const EnsembleChannel* found = nullptr;
            for (const auto& c : ens.channels)
                if (c.name == nm) found = &c;
            if (!found)
                throw std::invalid_argument(ens_path + ": has no dictionaries for channel " +
                                            std::string(1, nm) + " (use --channels)");
            cp.ensemble = found->ensemble;
            cp.ensemble_is_fp16 = true;
            cp.params.error_model = ErrorModel::Gram;
        } else {
            cp.ensemble = engine::random_orthonormal_ensemble(K, shape, seed * 3 + cp.slot);
            cp.params.error_model = ErrorModel::Energy;
        }
        if (ensemble_K && cp.ensemble.K != ensemble_K)
            throw std::invalid_argument("channels use different K; btfz files have one K");
        ensemble_K = cp.ensemble.K;
        cp.params.tau = uint32_t(std::min<long long>(taus[cp.slot], (long long)N));
        cp.params.epsilon = float(eps);
        cp.params.early_stop = !a.has("no-early-stop");
        plan.push_back(std::move(cp));
    }
    if (from_file && plan[0].ensemble.shape != shape)
        throw std::invalid_argument(ens_path + ": dictionaries of shape " +
                                    std::to_string(plan[0].ensemble.shape.m1) + "x" +
                                    std::to_string(plan[0].ensemble.shape.m2) + "x" +
                                    std::to_string(plan[0].ensemble.shape.nL) + "x" +
                                    std::to_string(plan[0].ensemble.shape.nV) + " do not match the source's data points " +
                                    std::to_string(shape.m1) + "x" + std::to_string(shape.m2) + "x" +
                                    std::to_string(shape.nL) + "x" + std::to_string(shape.nV) +
                                    " (patch x lights x views)");

    const uint32_t P = stream.patch_count();
    Material m;
    m.width = src->width();
    m.height = src->height();
    m.m1 = m1;
    m.m2 = m2;
    m.lights = src->lights();
    m.views = src->views();
    m.pre = pre;
    m.K = ensemble_K;
    m.writer = std::string("btfz ") + BTFZ_VERSION_STRING;
    WriteOptions wo;
    wo.tile_patches_x = tx;
    wo.tile_patches_y = ty;
    if (link) wo.external_ensemble = a.get("ensemble");
    wo.streams = stream_encoding == "plain" ? StreamEncoding::Plain : StreamEncoding::Layered;

    uint32_t batch = a.has("batch") ? uint32_t(a.get_int("batch", 1))
                                    : uint32_t(std::max<uint64_t>(1, (64ull << 20) / (N * 4 * (3 + ensemble_K))));
    if (batch < 1) throw cli::UsageError("--batch must be >= 1");
    batch = std::min(batch, P);

    std::unique_ptr<engine::Backend> dev;
    if (!a.has("reference")) dev = std::make_unique<engine::Backend>(a.get("device"));
    auto make = [&]() { return dev ? dev->make_kernels() : engine::make_reference_kernels(); };
    // Writer settings (META); with a budget they take part in the size, so they are known first.
    auto settings_json = [&](uint32_t tau_max) {
        std::ostringstream o;
        o << "{\"source\": \"" << cli::json_escape(src->describe()) << "\", \"device\": \""
          << cli::json_escape(dev ? dev->name() : std::string("cpu-reference")) << "\", \"ensemble\": \""
          << cli::json_escape(from_file ? ens_path : "random orthonormal, seed " + std::to_string(seed))
          << "\", \"epsilon\": " << eps << ", \"early_stop\": " << (a.has("no-early-stop") ? "false" : "true")
          << ", \"batch\": " << batch;
        if (budgeted)
            o << ", \"budget_bytes\": " << budget << ", \"budget_tau_max\": " << tau_max << ", \"budget_space\": \""
              << space << "\", \"budget_weights\": ["
              << num(weights[0]) << ", " << num(weights[1]) << ", " << num(weights[2]) << "]";
        o << "}";
        return o.str();
    };
    m.settings = settings_json(0);

    // Budget: the file with no coefficients must fit; the candidates per patch and channel follow from
    // what the budget leaves (formula bytes, 5 per coefficient), with room for the allocation to give
    // some patches and channels several times the mean.
    uint64_t empty_bytes = 0;
    uint32_t tau_max = 0;
    if (budgeted) {
        Material e = m;
        for (const auto& cp : plan) {
            SparseChannel s;
            s.name = cp.name;
            s.epsilon = cp.params.epsilon;
            s.error_model = cp.params.error_model;
            s.encoded_with_fp16 = cp.ensemble_is_fp16;
            s.ensemble = cp.ensemble;
            s.membership.assign(P, 0);
            s.counts.assign(P, 0);
            e.channels.push_back(std::move(s));
        }
        empty_bytes = write_material_memory(e, wo).size();
        if (empty_bytes > budget) {
            uint64_t dict = 0;
            for (const auto& cp : plan) dict += 2 * cp.ensemble.element_count();
            throw std::invalid_argument(
                "budget of " + std::to_string(budget) + " bytes (" + num(double(budget) / (2.0 * texels)) +
                " latents per texel) is smaller than the " + std::to_string(empty_bytes) +
                " bytes this file takes with no coefficients at all" +
                (link ? std::string(" (metadata, normalisation, per-patch membership and counts)")
                      : " (dictionaries " + std::to_string(dict) +
                            " bytes in fp16 before zstd, metadata, normalisation, per-patch membership and counts)") +
                "; raise the budget" + (link ? "" : ", use fewer --dicts or --link-ensemble"));
        }
        const double mean = double(budget - empty_bytes) / (5.0 * double(P) * double(plan.size()));
        tau_max = tau_max_flag ? uint32_t(tau_max_flag)
                               : uint32_t(std::max(16.0, std::min(65535.0, std::ceil(6.0 * mean))));
        tau_max = uint32_t(std::min<uint64_t>(tau_max, N));
        // The pool and the allocation's copies (engine/budget.hpp): 16 bytes a candidate.
        const uint64_t pool_bytes = uint64_t(P) * plan.size() * tau_max * 16;
        if (pool_bytes > (uint64_t(8) << 30))
            throw std::invalid_argument(src->describe() + ": " + std::to_string(P) + " patches x " +
                                        std::to_string(plan.size()) + " channels x tau_max " +
                                        std::to_string(tau_max) + " candidates need up to " +
                                        std::to_string(pool_bytes >> 20) +
                                        " MiB, beyond the 8 GiB in-memory limit; lower --budget-tau-max or the budget");
        for (auto& cp : plan) cp.params.tau = tau_max;
        m.settings = settings_json(tau_max);
    }

    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        stream.read(first, count, out[0], out[1], out[2]);
    };
    // A terminal gets one line rewritten in place; a log gets a line per update, at most every 10 s.
    const bool tty = isatty(2);
    double last_line = -1e9;
    auto progress = [&](const engine::CompressProgress& p) {
        if (quiet) return;
        const bool done = p.patches_done == p.patch_count;
        if (!tty && !done && p.seconds - last_line < 10) return;
        last_line = p.seconds;
        const double rate = p.patches_done / std::max(p.seconds, 1e-9);
        std::fprintf(stderr, "%s  %u/%u patches  %.2f patches/s  mean error %.3g  %.0f s left%s", tty ? "\r" : "",
                     p.patches_done, p.patch_count, rate, p.mean_error,
                     (p.patch_count - p.patches_done) / std::max(rate, 1e-9), tty ? "   " : "\n");
    };
    std::vector<engine::ChannelQuality> quality;
    m.channels = engine::compress_patches(make, P, shape, reader, plan, batch, progress, &quality);
    if (!quiet && tty) std::fprintf(stderr, "\n");

    // What the file is and its other way of counting the dictionaries: a material that names a shared
    // ensemble file, or one that embeds the dictionaries.
    std::vector<uint8_t> bytes;
    engine::BudgetFit fit;
    if (budgeted) {
        if (!quiet) std::fprintf(stderr, "  allocating %llu candidates to %llu bytes...\n",
                                 (unsigned long long)[&] { uint64_t n = 0; for (auto& c : m.channels) n += c.locations.size(); return n; }(),
                                 (unsigned long long)budget);
        engine::BudgetParams bp;
        bp.budget_bytes = budget;
        bp.weight = weights;
        bp.patch_weight = patch_weights;
        bp.write = wo;
        std::vector<uint32_t> slots;
        for (const auto& cp : plan) slots.push_back(cp.slot);
        fit = engine::fit_budget(m, slots, bp);
        m = std::move(fit.material);
        bytes = std::move(fit.bytes);
        // The error of what a reader decodes: fp16 values and dictionaries, texels inside the image.
        if (!quiet) std::fprintf(stderr, "  measuring the decoded error...\n");
        const std::string ens_dir =
            link ? std::filesystem::absolute(a.get("ensemble")).parent_path().string() : std::string();
        const Material back = read_material_memory(bytes.data(), bytes.size(), {}, ens_dir);
        quality = engine::decoded_quality(make, back, slots, reader, batch);
    } else {
        bytes = write_material_memory(m, wo);
    }
    uint64_t other_bytes = 0;  // linked: the file with dictionaries embedded; embedded: the file naming a shared ensemble
    uint64_t ensemble_file_bytes = 0;
    {
        WriteOptions other = wo;
        ScratchFile scratch;
        if (link) {
            other.external_ensemble.clear();
        } else if (from_file) {
            other.external_ensemble = a.get("ensemble");
        } else {
            // Random dictionaries have no file yet: write them as one to count the material that names it.
            EnsembleSet es;
            for (const auto& c : m.channels) es.channels.push_back(EnsembleChannel{c.name, c.tau, c.epsilon, c.ensemble});
            scratch.path = (std::filesystem::temp_directory_path() /
                            ("btfz_compress_ensemble." + std::to_string(::getpid()) + ".btfz"))
                               .string();
            write_ensemble(scratch.path, es);
            other.external_ensemble = scratch.path;
        }
        other_bytes = write_material_memory(m, other).size();
        const std::string counted = link || from_file ? ens_path : scratch.path;
        ensemble_file_bytes = std::filesystem::file_size(counted);
    }
    {
        io::AtomicOutput out(out_path);
        {
            std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
            f.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
            f.close();
            if (!f) throw std::runtime_error(out_path + ": cannot write the file");
        }
        out.commit();
    }
    if (link) {
        const auto od = std::filesystem::absolute(out_path).parent_path();
        const auto ed = std::filesystem::absolute(a.get("ensemble")).parent_path();
        if (std::filesystem::weakly_canonical(od) != std::filesystem::weakly_canonical(ed) && !quiet)
            std::fprintf(stderr, "note: readers look for %s in %s; copy it there\n",
                         std::filesystem::path(a.get("ensemble")).filename().c_str(), od.c_str());
    }

    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const uint64_t file_bytes = bytes.size();
    const uint64_t without_dict = link ? file_bytes : other_bytes, with_dict = link ? other_bytes : file_bytes;
    double err_all = 0, energy_all = 0, werr = 0;
    for (size_t i = 0; i < m.channels.size(); ++i) {
        err_all += quality[i].mean_error;
        energy_all += quality[i].mean_energy;
        werr += weights[plan[i].slot] * quality[i].mean_error;
    }
    const double snr_all = 10 * std::log10(energy_all / std::max(err_all, 1e-300));
    if (json) {
        std::ostringstream o;
        o << "{\n  \"file\": \"" << cli::json_escape(out_path) << "\",\n  \"width\": " << m.width
          << ",\n  \"height\": " << m.height << ",\n  \"patches\": " << P << ",\n  \"K\": " << m.K
          << ",\n  \"bytes\": " << file_bytes << ",\n  \"bytes_per_texel\": " << num(double(file_bytes) / texels)
          << ",\n  \"latents_per_texel\": " << num(double(file_bytes) / (2.0 * texels))
          << ",\n  \"dictionaries_embedded\": " << (link ? "false" : "true")
          << ",\n  \"bytes_with_dictionaries\": " << with_dict
          << ",\n  \"bytes_without_dictionaries\": " << without_dict
          << ",\n  \"latents_per_texel_without_dictionaries\": " << num(double(without_dict) / (2.0 * texels))
          << ",\n  \"ensemble_file_bytes\": " << ensemble_file_bytes;
        if (budgeted)
            o << ",\n  \"budget_bytes\": " << budget << ",\n  \"budget_space\": \"" << space
              << "\",\n  \"budget_latents_per_texel\": "
              << num(double(budget) / (2.0 * texels)) << ",\n  \"budget_used\": " << num(double(file_bytes) / budget)
              << ",\n  \"empty_file_bytes\": " << fit.empty_bytes << ",\n  \"tau_max\": " << tau_max
              << ",\n  \"candidates\": " << fit.pool_coefficients << ",\n  \"files_measured\": " << fit.files
              << ",\n  \"pool_exhausted\": " << (fit.pool_exhausted ? "true" : "false")
              << ",\n  \"lists_at_tau_max\": " << fit.whole_lists << ",\n  \"threshold\": " << num(fit.threshold)
              << ",\n  \"weighted_error\": " << num(werr);
        o << ",\n  \"error_measured_on\": \"" << (budgeted ? "decoded file, texels inside the image" : "Algorithm 2, data points")
          << "\",\n  \"snr_db\": " << num(snr_all) << ",\n  \"channels\": [";
        uint64_t coeffs_all = 0;
        for (size_t i = 0; i < m.channels.size(); ++i) {
            const auto& c = m.channels[i];
            coeffs_all += c.locations.size();
            o << (i ? ",\n" : "\n") << "    {\"name\": \"" << c.name << "\", \"tau\": " << c.tau
              << ", \"coefficients\": " << c.locations.size()
              << ", \"coefficients_per_patch\": " << num(double(c.locations.size()) / P);
            if (budgeted) o << ", \"weight\": " << num(weights[plan[i].slot]);
            o << ", \"error\": " << num(quality[i].mean_error) << ", \"energy\": " << num(quality[i].mean_energy)
              << ", \"snr_db\": " << num(snr_db(quality[i])) << ", \"reached\": " << quality[i].reached << "}";
        }
        o << "\n  ],\n  \"coefficients\": " << coeffs_all << ",\n  \"device\": \""
          << cli::json_escape(dev ? dev->name() : std::string("cpu-reference")) << "\",\n  \"seconds\": " << num(secs)
          << "\n}\n";
        std::printf("%s", o.str().c_str());
        return 0;
    }
    std::printf("%s: %u x %u texels, %u patches of %ux%u, %zu lights x %zu views, K = %u\n", out_path.c_str(),
                m.width, m.height, P, m1, m2, m.lights.size(), m.views.size(), m.K);
    if (budgeted)
        std::printf("  budget %llu bytes (%.3g latents per texel): file %llu bytes (%.2f%% of the budget), %.3g bytes "
                    "and %.3g latents per texel\n",
                    (unsigned long long)budget, double(budget) / (2.0 * texels), (unsigned long long)file_bytes,
                    100.0 * double(file_bytes) / budget, double(file_bytes) / texels, double(file_bytes) / (2.0 * texels));
    else
        std::printf("  file %llu bytes, %.3g bytes and %.3g latents per texel\n", (unsigned long long)file_bytes,
                    double(file_bytes) / texels, double(file_bytes) / (2.0 * texels));
    std::printf("  dictionaries %s: with them in the file %llu bytes, naming a shared ensemble file %llu bytes "
                "(%.3g latents per texel; the ensemble file: %llu bytes, counted once for many materials)\n",
                link ? "in the shared ensemble file" : "embedded", (unsigned long long)with_dict,
                (unsigned long long)without_dict, double(without_dict) / (2.0 * texels),
                (unsigned long long)ensemble_file_bytes);
    if (budgeted)
        std::printf("  allocation in %s space: weights Y,U,V %s%s,%s,%s; %llu of %llu candidates (tau_max %u) kept, "
                    "%u files measured, empty file %llu bytes%s%s\n",
                    space.c_str(), patch_weights.empty() ? "" : "(mean over patches) ", num(weights[0]).c_str(), num(weights[1]).c_str(), num(weights[2]).c_str(),
                    (unsigned long long)fit.coefficients, (unsigned long long)fit.pool_coefficients, tau_max, fit.files,
                    (unsigned long long)fit.empty_bytes,
                    fit.pool_exhausted ? "; every candidate fits: raise --budget-tau-max to use the rest" : "",
                    fit.whole_lists ? ("; " + std::to_string(fit.whole_lists) +
                                       " patch channels keep all tau_max (raising --budget-tau-max may help)")
                                          .c_str()
                                    : "");
    for (size_t i = 0; i < m.channels.size(); ++i) {
        const auto& c = m.channels[i];
        const auto& q = quality[i];
        const double coeffs = double(c.locations.size()) / P;
        if (budgeted)
            std::printf("  %c: %zu coefficients, %.1f per patch (at most %u), decoded error %.3g per element (SNR %.2f "
                        "dB, normalised space), %u/%u patches within epsilon, %s errors\n",
                        c.name, c.locations.size(), coeffs, c.tau, q.mean_error, snr_db(q), q.reached, P,
                        c.error_model == ErrorModel::Gram ? "Gram" : "energy");
        else
            std::printf("  %c: tau %u, %.1f coefficients per patch, error %.3g per element (SNR %.2f dB, normalised "
                        "space), %u/%u patches reached epsilon, %s errors\n",
                        c.name, c.tau, coeffs, q.mean_error, snr_db(q), q.reached, P,
                        c.error_model == ErrorModel::Gram ? "Gram" : "energy");
    }
    if (budgeted) std::printf("  all channels: SNR %.2f dB (normalised space)\n", snr_all);
    std::printf("  %.1f s on %s\n", secs, dev ? dev->name().c_str() : "the CPU reference");
    return 0;
}

}  // namespace btfz::cmd
