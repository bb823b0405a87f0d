// btfz compress: source -> pre-processing -> patch batches -> engine (Algorithm 2) -> .btfz writer.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include "btfz/engine/backend.hpp"
#include "btfz/engine/compress.hpp"
#include "btfz/engine/context.hpp"
#include "btfz/engine/ensemble.hpp"
#include "btfz/format.hpp"
#include "btfz/io/preprocess.hpp"
#include "btfz/io/source.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz compress SRC --out FILE.btfz [options]\n"
    "  SRC                  a Bonn .btf file, an image folder, or synth:PRESET[,size=N][,sampling=S][,seed=S]\n"
    "  --ensemble FILE      dictionaries from an ensemble .btfz (btfz train); without it: --dicts K\n"
    "                       random orthonormal dictionaries (an untrained baseline)\n"
    "  --dicts K            dictionaries per channel without --ensemble (default 8)\n"
    "  --seed S             seed of the random dictionaries (default 1)\n"
    "  --tau Y,U,V          coefficients per patch and channel, one value for all (default 885,64,64,\n"
    "                       capped at the data-point size)\n"
    "  --epsilon E          error threshold per element in the normalised space (default 1e-5)\n"
    "  --channels Y,U,V     channels to encode (default all)\n"
    "  --patch AxB          patch size in texels (default 10x10)\n"
    "  --batch N            patches per device batch (default: as many as fit 64 MiB)\n"
    "  --no-log --no-yuv --no-normalize   switch pre-processing steps off\n"
    "  --no-early-stop      always keep tau coefficients\n"
    "  --tile AxB           spatial tile of the streams, in patches (default 8x8)\n"
    "  --reference          run the plain C++ reference kernels instead of Vulkan\n"
    "  --device SEL         Vulkan device (index or name substring; default $BTFZ_DEVICE or best)\n"
    "  --quiet              no progress line\n";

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

}  // namespace

int compress(const Argv& argv) {
    cli::Args a(argv, {"help", "no-log", "no-yuv", "no-normalize", "no-early-stop", "reference", "quiet"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    a.allow_only({"help", "out", "ensemble", "dicts", "seed", "tau", "epsilon", "channels", "patch", "batch",
                  "no-log", "no-yuv", "no-normalize", "no-early-stop", "tile", "reference", "device", "quiet"});
    if (a.positional().size() != 1) throw cli::UsageError("expected one source (see --help)");
    const std::string out_path = a.need("out");
    uint32_t m1 = 10, m2 = 10, tx = 8, ty = 8;
    if (a.has("patch")) parse_pair("patch", a.get("patch"), m1, m2);
    if (a.has("tile")) parse_pair("tile", a.get("tile"), tx, ty);
    const double eps = a.get_double("epsilon", 1e-5);
    if (!(eps >= 0) || !std::isfinite(eps)) throw cli::UsageError("--epsilon " + a.get("epsilon") + " must be >= 0");

    std::vector<char> names;
    for (const auto& c : split(a.get("channels", "Y,U,V"), ',')) {
        if (c.size() != 1 || std::string("YUV").find(c[0]) == std::string::npos)
            throw cli::UsageError("--channels: '" + c + "' is not one of Y, U, V");
        names.push_back(c[0]);
    }
    if (names.empty()) throw cli::UsageError("--channels is empty");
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

    const auto t0 = std::chrono::steady_clock::now();
    auto src = io::open_source(a.positional()[0]);
    io::PreprocessOptions po;
    po.log = !a.has("no-log");
    po.yuv = !a.has("no-yuv");
    po.normalize = !a.has("no-normalize");
    // The writer takes the whole material, so its coefficient streams live in memory until the file
    // is written: refuse sizes whose worst case (every patch at tau) would not fit comfortably, before
    // any pass over the source.
    {
        const uint64_t patches = uint64_t((src->width() + m1 - 1) / m1) * ((src->height() + m2 - 1) / m2);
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
    const bool quiet = a.has("quiet");
    if (!quiet) std::fprintf(stderr, "btfz compress: %s, statistics pass...\n", src->describe().c_str());
    const Preprocess pre = io::compute_statistics(*src, po);
    io::PatchStream stream(*src, pre, m1, m2);
    const Shape shape = stream.shape();
    const uint64_t N = shape.size();
    if (N >= (uint64_t(1) << 24))
        throw std::invalid_argument("data point size m1*m2*nL*nV = " + std::to_string(N) +
                                    " must be < 2^24 (3-byte locations); use a smaller --patch");

    // Dictionaries: from an ensemble file (fp16 as stored: errors by the Gram model) or random.
    std::vector<engine::ChannelPlan> plan;
    EnsembleSet ens;
    const bool from_file = a.has("ensemble");
    if (from_file) ens = read_ensemble(a.get("ensemble"));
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
                throw std::invalid_argument(a.get("ensemble") + ": has no dictionaries for channel " +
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

    const uint32_t P = stream.patch_count();

    uint32_t batch = a.has("batch") ? uint32_t(a.get_int("batch", 1))
                                    : uint32_t(std::max<uint64_t>(1, (64ull << 20) / (N * 4 * (3 + ensemble_K))));
    if (batch < 1) throw cli::UsageError("--batch must be >= 1");
    batch = std::min(batch, P);

    std::unique_ptr<engine::Backend> dev;
    if (!a.has("reference")) dev = std::make_unique<engine::Backend>(a.get("device"));
    auto make = [&]() { return dev ? dev->make_kernels() : engine::make_reference_kernels(); };
    auto reader = [&](uint32_t first, uint32_t count, float* const out[3]) {
        stream.read(first, count, out[0], out[1], out[2]);
    };
    auto progress = [&](const engine::CompressProgress& p) {
        if (quiet) return;
        const double rate = p.patches_done / std::max(p.seconds, 1e-9);
        std::fprintf(stderr, "\r  %u/%u patches  %.2f patches/s  mean error %.3g  %.0f s left   ", p.patches_done,
                     p.patch_count, rate, p.mean_error, (p.patch_count - p.patches_done) / std::max(rate, 1e-9));
    };
    Material m;
    m.width = src->width();
    m.height = src->height();
    m.m1 = m1;
    m.m2 = m2;
    m.lights = src->lights();
    m.views = src->views();
    m.pre = pre;
    m.K = ensemble_K;
    std::vector<engine::ChannelQuality> quality;
    m.channels = engine::compress_patches(make, P, shape, reader, plan, batch, progress, &quality);
    if (!quiet) std::fprintf(stderr, "\n");
    m.writer = std::string("btfz ") + BTFZ_VERSION_STRING;
    std::ostringstream settings;
    settings << "{\"source\": \"" << cli::json_escape(src->describe()) << "\", \"device\": \""
             << cli::json_escape(dev ? dev->name() : std::string("cpu-reference")) << "\", \"ensemble\": \""
             << cli::json_escape(from_file ? a.get("ensemble") : "random orthonormal, seed " + std::to_string(seed))
             << "\", \"epsilon\": " << eps << ", \"early_stop\": " << (a.has("no-early-stop") ? "false" : "true")
             << ", \"batch\": " << batch << "}";
    m.settings = settings.str();
    WriteOptions wo;
    wo.tile_patches_x = tx;
    wo.tile_patches_y = ty;
    write_material(out_path, m, wo);

    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: %u x %u texels, %u patches of %ux%u, %zu lights x %zu views, K = %u\n", out_path.c_str(),
                m.width, m.height, P, m1, m2, m.lights.size(), m.views.size(), m.K);
    for (size_t i = 0; i < m.channels.size(); ++i) {
        const auto& c = m.channels[i];
        const auto& q = quality[i];
        const double coeffs = double(c.locations.size()) / P;
        std::printf("  %c: tau %u, %.1f coefficients per patch, error %.3g per element (SNR %.2f dB, normalised "
                    "space), %u/%u patches reached epsilon, %s errors\n",
                    c.name, c.tau, coeffs, q.mean_error, 10 * std::log10(q.mean_energy / std::max(q.mean_error, 1e-300)),
                    q.reached, P, c.error_model == ErrorModel::Gram ? "Gram" : "energy");
    }
    std::printf("  %.1f s on %s\n", secs, dev ? dev->name().c_str() : "the CPU reference");
    return 0;
}

}  // namespace btfz::cmd
