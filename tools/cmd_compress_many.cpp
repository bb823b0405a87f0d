// btfz compress-many: every material of a list through pipeline::compress with one ensemble, into
// one folder, with a summary table (summary.csv, summary.json). Under mpirun rank 0 hands the
// materials out one at a time to the ranks as they free up (pipeline::mpi::work_queue); without
// MPI one process does them all. Outputs that already exist and validate are skipped (resume).
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/json_text.hpp"
#include "btfz/pipeline/compress_many.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "btfz/validate.hpp"
#include "cli.hpp"
#include "commands.hpp"
#include "mpi_guard.hpp"

namespace btfz::cmd {

namespace {

const char* kHelp =
    "btfz compress-many --list materials.txt --out-dir DIR [--ensemble E.btfz] [--budget-latents N |\n"
    "                   --tau Y,U,V] [--link-ensemble] [--patch AxB] [--tile AxB] [--channels Y,U,V]\n"
    "                   [--device SEL|local-rank|A,B,..] [--reference] [--psnr-pairs 100] [--json] [--quiet]\n"
    "Compresses every source of the list (one per line, as `btfz compress` takes it: a .btf file, an\n"
    "image folder or synth:PRESET,...; blank lines and lines starting with # are skipped) with the same\n"
    "options into DIR/NAME.btfz, NAME from the source's file name (synth: the preset and parameters;\n"
    "a name met twice gets _LINE appended). Writes DIR/summary.csv and DIR/summary.json (material,\n"
    "output, status, bytes, SNR of the compress report in the normalised space, overall and per\n"
    "channel, seconds, and the linear-RGB PSNR of the decoded file against its source as btfz compare\n"
    "measures it over --psnr-pairs random pairs, 0: none), rewritten as each material finishes. Outputs that exist and validate are\n"
    "skipped (status skipped; figures kept from the previous summary), so a stopped run resumes.\n"
    "Under mpirun -np N, rank 0 hands out the materials one at a time to ranks 1..N-1 as they free up\n"
    "(N - 1 workers; rank 0 only dispatches and writes the summary). --device local-rank: the Vulkan\n"
    "device of this rank's index on its machine; A,B,..: one selector per local rank.\n"
    "Exit 4 when a material failed.\n";

std::array<uint32_t, 2> pair_opt(const cli::Args& a, const char* flag, std::array<uint32_t, 2> dflt, uint32_t max) {
    return a.has(flag) ? pipeline::parse_pair(flag, a.get(flag), max) : dflt;
}

int compress_many_rank(const Argv& argv) {
    cli::Args a(argv, {"help", "json", "quiet", "link-ensemble", "reference"});
    a.allow_only({"help", "json", "quiet", "list", "out-dir", "ensemble", "budget-latents", "tau", "link-ensemble",
                  "patch", "tile", "channels", "device", "reference", "psnr-pairs"});
    if (a.has("help")) {
        std::printf("%s", kHelp);
        return 0;
    }
    if (!a.positional().empty()) throw cli::UsageError("unexpected argument '" + a.positional()[0] + "'");
    const std::string list_path = a.need("list"), dir = a.need("out-dir");
    pipeline::CompressParams p;
    p.ensemble = a.get("ensemble");
    p.link_ensemble = a.has("link-ensemble");
    if (a.has("budget-latents")) p.budget_latents = pipeline::parse_number("budget_latents", a.get("budget-latents"));
    if (a.has("tau")) {
        const auto t = pipeline::parse_taus("tau", a.get("tau"), 3);
        p.tau = std::array<uint32_t, 3>{t[0], t[1], t[2]};
    }
    p.patch = pair_opt(a, "patch", p.patch, pipeline::kPatchMax);
    p.tile = pair_opt(a, "tile", p.tile, pipeline::kTileMax);
    p.channels = a.get("channels", "Y,U,V");
    p.device = a.get("device");
    p.reference = a.has("reference");
    p.validate();
    const bool quiet = a.has("quiet"), json_out = a.has("json");

    pipeline::Note note;
    if (!quiet) note = [](const std::string& s) { std::fprintf(stderr, "compress-many: %s\n", s.c_str()); };
    const long long psnr_pairs = a.has("psnr-pairs") ? pipeline::parse_int("psnr_pairs", a.get("psnr-pairs")) : 100;
    if (psnr_pairs < 0) throw cli::UsageError("--psnr-pairs must be >= 0 (0: no PSNR)");
    const pipeline::ManyReport r = pipeline::compress_many(list_path, dir, p, note, uint64_t(psnr_pairs));
    if (!r.root) return 0;
    const std::string& summary = r.summary_json;
    const uint64_t failed = r.failed;
    const size_t materials = r.materials;
    if (json_out) std::fputs(summary.c_str(), stdout);
    if (!quiet) std::fprintf(stderr, "wrote %s/summary.csv and summary.json\n", dir.c_str());
    if (failed) {
        std::fprintf(stderr, "btfz compress-many: %llu of %zu material(s) failed (see %s/summary.csv)\n",
                     (unsigned long long)failed, materials, dir.c_str());
        return cli::kFailed;
    }
    return 0;
}

}  // namespace

int compress_many(const Argv& argv) { return run_as_rank("compress-many", [&] { return compress_many_rank(argv); }); }

}  // namespace btfz::cmd
