// btfz info, validate and plan: thin shells over the format library (spec section "Tool output").
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "btfz/format.hpp"
#include "btfz/info.hpp"
#include "btfz/validate.hpp"
#include "btfz/pipeline/params.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace btfz::cmd {
namespace {

bool wants_help(const Argv& a) {
    for (const auto& s : a)
        if (s == "--help" || s == "-h") return true;
    return false;
}

std::string one_file(const cli::Args& args, const char* cmd) {
    if (args.positional().size() != 1) throw cli::UsageError(std::string(cmd) + " takes exactly one FILE (or - for stdin)");
    return args.positional()[0];
}

// FILE or `-` (stdin, read into memory). A FIFO, device or folder is refused before it is opened:
// opening a FIFO for reading blocks until a writer appears (issue 11, defect 2).
struct Input {
    std::string path;  // as the user gave it
    std::vector<uint8_t> bytes;  // stdin's bytes when path is "-"
    bool from_stdin() const { return cli::is_stdin(path); }
};
Input open_input(const std::string& path) {
    Input in{path, {}};
    if (in.from_stdin()) {
        in.bytes = cli::read_stdin();
        return in;
    }
    const std::string why = cli::not_regular_file(path);
    if (!why.empty()) throw IoError(why);
    return in;
}

// "400x400" -> (400, 400)
void parse_pair(const std::string& opt, const std::string& s, uint32_t& a, uint32_t& b) {
    const auto v = pipeline::parse_pair(opt.c_str(), s, 0xFFFFFFFFu);
    a = v[0];
    b = v[1];
}

// Y[,U[,V]]: the storage formula takes tau 0 (a channel with no coefficients) up to the format's
// two-byte count.
std::vector<uint32_t> parse_taus(const std::string& s) {
    std::vector<uint32_t> t;
    for (const auto& item : pipeline::split(s, ',')) {
        const long long v = pipeline::parse_int("tau", item);
        if (v < 0 || v > pipeline::kTauMax)
            throw cli::UsageError("--tau: each tau must be 0.." + std::to_string(pipeline::kTauMax));
        t.push_back(uint32_t(v));
    }
    if (t.empty() || t.size() > 3) throw cli::UsageError("--tau: one to three values (Y,U,V)");
    return t;
}

}  // namespace

int info(const Argv& argv) {
    if (wants_help(argv)) {
        std::printf("usage: btfz info FILE|- [--json]\n  version, metadata, chunk table, per-channel streams beside the storage formula;\n"
                    "  - reads the file from stdin. Exit 0, 2 cannot read, 3 invalid file, 1 usage\n");
        return cli::kOk;
    }
    cli::Args args(argv, {"json"});
    args.allow_only({"json"});
    const std::string path = one_file(args, "info");
    try {
        const Input in = open_input(path);
        const bool json = args.has("json");
        const std::string out = in.from_stdin() ? (json ? info_json_memory(in.bytes.data(), in.bytes.size())
                                                        : info_text_memory(in.bytes.data(), in.bytes.size()))
                                                : (json ? info_json(path) : info_text(path));
        std::fputs(out.c_str(), stdout);
        return cli::kOk;
    } catch (const IoError& e) {
        std::fprintf(stderr, "btfz info: %s\n", e.what());
        return cli::kIo;
    } catch (const FormatError& e) {
        std::fprintf(stderr, "btfz info: %s: %s (btfz validate lists every problem)\n", path.c_str(), e.what());
        return cli::kInvalid;
    }
}

int validate(const Argv& argv) {
    if (wants_help(argv)) {
        std::printf("usage: btfz validate FILE|- [--json]\n  every check of spec/btfz-v1.md; - reads the file from stdin (an external ensemble\n"
                    "  is then looked up in the current folder); exit 0 valid, 3 invalid, 2 cannot read, 1 usage\n");
        return cli::kOk;
    }
    cli::Args args(argv, {"json"});
    args.allow_only({"json"});
    const std::string path = one_file(args, "validate");
    ValidationResult r;
    try {
        const Input in = open_input(path);
        r = in.from_stdin() ? validate_memory(in.bytes.data(), in.bytes.size(), {}, ".") : validate_file(path);
    } catch (const IoError& e) {
        std::fprintf(stderr, "btfz validate: %s\n", e.what());
        return cli::kIo;
    }
    const std::string out = args.has("json") ? validation_json(r) : validation_text(r, path == "-" ? "<stdin>" : path);
    std::fputs(out.c_str(), stdout);
    return r.valid() ? cli::kOk : cli::kInvalid;
}

int plan(const Argv& argv) {
    if (wants_help(argv)) {
        std::printf(
            "usage: btfz plan --size WxH --patch AxB --sampling ubo2014|N|LxV --dicts K\n"
            "                 (--tau Y[,U[,V]] | --budget BYTES | --budget-latents N) [--json]\n"
            "  storage of the SparseBTF formula before compressing. With a budget, U and V keep their\n"
            "  --tau values (default 64, 64) and Y gets the largest tau that fits. --budget-latents N\n"
            "  means the bytes of N fp16 latent values per texel (2 N W H).\n");
        return cli::kOk;
    }
    cli::Args args(argv, {"json"});
    args.allow_only({"size", "patch", "sampling", "dicts", "tau", "budget", "budget-latents", "json"});
    if (!args.positional().empty()) throw cli::UsageError("plan takes no positional arguments");
    uint32_t W, H, m1, m2, nL, nV;
    parse_pair("size", args.need("size"), W, H);
    parse_pair("patch", args.need("patch"), m1, m2);
    const std::string sampling = args.need("sampling");
    if (sampling == "ubo2014") {
        nL = nV = 151;
    } else if (sampling.find('x') != std::string::npos) {
        parse_pair("sampling", sampling, nL, nV);
    } else {
        const long long n = cli::Args::parse_int("sampling", sampling);
        if (n <= 0 || n > 0xFFFFFF) throw cli::UsageError("--sampling: ubo2014, a direction count or LxV");
        nL = nV = uint32_t(n);
    }
    const long long K = cli::Args::parse_int("dicts", args.need("dicts"));
    if (K < 1 || K > 256) throw cli::UsageError("--dicts: K must be 1..256 (one-byte membership)");
    const Shape s{m1, m2, nL, nV};
    if (s.size() >= (1u << 24)) throw cli::UsageError("m1*m2*nL*nV must be < 2^24 (three-byte locations)");
    const uint64_t patches64 = uint64_t((uint64_t(W) + m1 - 1) / m1) * ((uint64_t(H) + m2 - 1) / m2);
    if (patches64 > 0xFFFFFFFFull) throw cli::UsageError("too many patches");
    const uint32_t P = uint32_t(patches64);

    const bool by_bytes = args.has("budget"), by_latents = args.has("budget-latents");
    if (by_bytes && by_latents) throw cli::UsageError("give --budget or --budget-latents, not both");
    std::vector<uint32_t> tau = args.has("tau") ? parse_taus(args.get("tau")) : std::vector<uint32_t>{};
    long long budget = -1;
    if (by_bytes || by_latents) {
        if (by_bytes) {
            budget = cli::Args::parse_int("budget", args.get("budget"));
        } else {
            const double n = cli::Args::parse_double("budget-latents", args.get("budget-latents"));
            if (!(n > 0)) throw cli::UsageError("--budget-latents must be positive");
            budget = (long long)std::floor(2.0 * n * double(W) * double(H));
        }
        if (budget <= 0) throw cli::UsageError("the budget must be positive");
        if (tau.empty()) tau = {0, 64, 64};
        if (tau.size() == 1) tau[0] = 0;
        tau[0] = 0;
        const long long fixed = (long long)storage_formula_bytes(P, s, uint32_t(K), tau);
        const long long per_tau = 5ll * P;  // 3 location + 2 value bytes per patch
        if (budget < fixed) {
            std::fprintf(stderr, "btfz plan: the budget of %lld bytes is below the %lld bytes needed with tau_Y = 0\n", budget, fixed);
            return cli::kFailed;
        }
        long long ty = (budget - fixed) / per_tau;
        ty = std::min<long long>({ty, (long long)pipeline::kTauMax, (long long)s.size()});
        tau[0] = uint32_t(ty);
    }
    if (tau.empty()) throw cli::UsageError("give --tau, --budget or --budget-latents");
    for (uint32_t t : tau)
        if (t > s.size()) throw cli::UsageError("tau must be <= m1*m2*nL*nV");

    const char* names = "YUV";
    uint64_t coeff = 0, dict = 0;
    std::vector<StorageTerms> terms;
    for (uint32_t t : tau) {
        terms.push_back(storage_formula_channel(P, s, uint32_t(K), t));
        coeff += terms.back().total() - terms.back().dictionary;
        dict += terms.back().dictionary;
    }
    const uint64_t total = storage_formula_bytes(P, s, uint32_t(K), tau);
    const double latents = double(total) / (2.0 * double(W) * double(H));
    using ull = unsigned long long;
    if (args.has("json")) {
        std::printf("{\n  \"width\": %u, \"height\": %u, \"patch\": [%u, %u], \"patches\": %u, \"lights\": %u, \"views\": %u, \"K\": %lld,\n",
                    W, H, m1, m2, P, nL, nV, K);
        std::printf("  \"channels\": [");
        for (size_t c = 0; c < tau.size(); ++c) {
            const StorageTerms& t = terms[c];
            std::printf("%s\n    {\"name\": \"%c\", \"tau\": %u, \"membership\": %llu, \"counts\": %llu, \"locations\": %llu, \"values\": %llu, "
                        "\"dictionary\": %llu, \"total\": %llu}",
                        c ? "," : "", names[c], tau[c], ull(t.membership), ull(t.counts), ull(t.locations), ull(t.values), ull(t.dictionary),
                        ull(t.total()));
        }
        std::printf("\n  ],\n  \"coefficient_bytes\": %llu, \"dictionary_bytes\": %llu, \"total_bytes\": %llu,\n", ull(coeff), ull(dict), ull(total));
        std::printf("  \"latents_per_texel\": %.4f, \"budget_bytes\": %s\n}\n", latents, budget < 0 ? "null" : std::to_string(budget).c_str());
    } else {
        std::printf("%u x %u texels, %u x %u patches: %u patches; %u light x %u view directions; K = %lld\n", W, H, m1, m2, P, nL, nV, K);
        std::printf("channel    tau    membership        counts     locations        values    dictionary         total\n");
        for (size_t c = 0; c < tau.size(); ++c) {
            const StorageTerms& t = terms[c];
            std::printf("%c       %6u %13llu %13llu %13llu %13llu %13llu %13llu\n", names[c], tau[c], ull(t.membership), ull(t.counts),
                        ull(t.locations), ull(t.values), ull(t.dictionary), ull(t.total()));
        }
        std::printf("coefficients %llu bytes, dictionaries %llu bytes\n", ull(coeff), ull(dict));
        std::printf("total_bytes %llu (%.4f fp16 latent values per texel)\n", ull(total), latents);
        if (budget >= 0) std::printf("budget %lld bytes, %lld left\n", budget, budget - (long long)total);
    }
    return cli::kOk;
}

}  // namespace btfz::cmd
