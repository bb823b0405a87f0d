// btfz: one command-line program, a subcommand per job.
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "btfz/format.hpp"
#include "btfz/pipeline/params.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "cli.hpp"
#include "commands.hpp"

namespace {
struct Command {
    const char* name;
    int (*run)(const btfz::cmd::Argv&);
    const char* help;
};

const Command kCommands[] = {
    {"compress", btfz::cmd::compress, "compress a BTF source into a .btfz material"},
    {"compress-many", btfz::cmd::compress_many, "compress a list of materials into a folder (MPI work queue under mpirun)"},
    {"train", btfz::cmd::train, "train a dictionary ensemble (Algorithm 1) into an ensemble .btfz"},
    {"merge-ensembles", btfz::cmd::merge_ensembles, "one ensemble from the dictionaries of several"},
    {"info", btfz::cmd::info, "describe a .btfz file (chunks, streams, storage formula)"},
    {"validate", btfz::cmd::validate, "check a .btfz file against the spec"},
    {"plan", btfz::cmd::plan, "storage breakdown and tau for a budget, before compressing"},
    {"export", btfz::cmd::export_image, "write one light/view image of a source or .btfz as EXR"},
    {"render", btfz::cmd::render, "render a .btfz (or compare with its source) to EXR"},
    {"compare", btfz::cmd::compare, "quality of a .btfz against its source, beside PCA at the same bytes"},
    {"import-sparsebtf", btfz::cmd::import_sparsebtf, "convert the SparseBTF release files into .btfz"},
    {"devices", btfz::cmd::devices, "list Vulkan devices and their limits"},
    {"bench", btfz::cmd::bench, "benchmarks: projection, encode, train, sources, decode, dfmf"},
};

const Command* find(const char* name) {
    for (const auto& c : kCommands)
        if (!std::strcmp(name, c.name)) return &c;
    return nullptr;
}

// For every command, before it starts: `--out -` is refused (every --out names a file), and so is an
// --out that is the same existing file as any other word on the line (an input: `compress
// --ensemble e.btfz --out e.btfz` replaced the ensemble before, issue 11 defect 5). Only words
// that exist and share the inode count, so values such as "2" or "synth:..." never match.
void check_outputs(const char* command, const btfz::cmd::Argv& args) {
    // Commands without --out leave it to their own "unknown option" check.
    for (const char* no_out : {"info", "validate", "plan", "compare", "devices", "bench"})
        if (!std::strcmp(command, no_out)) return;
    std::vector<std::string> outs, words;
    for (size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a == "--") break;
        if ((a == "--out" || a == "--ensemble-out") && i + 1 < args.size()) outs.push_back(args[++i]);
        else if (a.rfind("--out=", 0) == 0) outs.push_back(a.substr(6));
        else if (a.rfind("--ensemble-out=", 0) == 0) outs.push_back(a.substr(15));
        else if (a.rfind("--", 0) == 0 && a.find('=') != std::string::npos) words.push_back(a.substr(a.find('=') + 1));
        else words.push_back(a);
    }
    for (const auto& o : outs) btfz::cli::check_out(o, {});
    std::error_code ec;
    // An output folder that is missing or not writable: exit 2 now, not exit 4 after the work.
    for (const auto& o : outs) {
        const std::filesystem::path p(o);
        const std::filesystem::path dir = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
        if (!std::filesystem::is_directory(dir, ec))
            throw btfz::IoError("cannot write " + o + ": folder " + dir.string() + " does not exist");
        if (::access(dir.c_str(), W_OK) != 0)
            throw btfz::IoError("cannot write " + o + ": folder " + dir.string() + " is not writable");
    }
    for (const auto& o : outs) {
        if (!std::filesystem::exists(o, ec)) continue;
        for (const auto& w : words)
            if (!w.empty() && w[0] != '-' && std::filesystem::exists(w, ec) && std::filesystem::equivalent(o, w, ec))
                throw btfz::cli::UsageError("--out " + o + " is also an input (" + w + "); refusing to overwrite it");
    }
}

// Runs a command, mapping exceptions to the exit-code table of cli.hpp.
int run(const Command& c, const btfz::cmd::Argv& args) {
    try {
        check_outputs(c.name, args);
        return c.run(args);
    } catch (const btfz::cli::UsageError& e) {
        std::fprintf(stderr, "btfz %s: %s (see btfz %s --help)\n", c.name, e.what(), c.name);
        return btfz::cli::kUsage;
    } catch (const btfz::pipeline::ParamError& e) {
        // A pipeline parameter out of range or in conflict: the same as a bad command line, with the
        // parameters spelt as this tool's flags.
        std::fprintf(stderr, "btfz %s: %s (see btfz %s --help)\n", c.name, e.cli_message().c_str(), c.name);
        return btfz::cli::kUsage;
    } catch (const btfz::pipeline::InputError& e) {
        std::fprintf(stderr, "btfz %s: %s\n", c.name, e.what());
        return btfz::cli::kInvalid;
    } catch (const btfz::IoError& e) {
        std::fprintf(stderr, "btfz %s: %s\n", c.name, e.what());
        return btfz::cli::kIo;
    } catch (const btfz::FormatError& e) {
        std::fprintf(stderr, "btfz %s: %s\n", c.name, e.what());
        return btfz::cli::kInvalid;
    } catch (const btfz::cli::InputError& e) {
        std::fprintf(stderr, "btfz %s: %s\n", c.name, e.what());
        return btfz::cli::kInvalid;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "btfz %s: error: %s\n", c.name, e.what());
        return btfz::cli::kFailed;
    }
}

// `btfz CMD ... -h ...` is `btfz CMD --help` whatever else is on the line (so a missing required
// option never hides the help). Leading words are kept for commands with subcommands
// (`btfz bench train -h`).
btfz::cmd::Argv help_argv(const btfz::cmd::Argv& args) {
    btfz::cmd::Argv h;
    for (const auto& a : args) {
        if (a.empty() || a[0] == '-') break;
        h.push_back(a);
    }
    h.push_back("--help");
    return h;
}

void usage(FILE* f) {
    std::fprintf(f, "btfz %s: SparseBTF compression of measured BTFs\n\nusage: btfz COMMAND [ARGS]\n\n",
                 BTFZ_VERSION_STRING);
    for (const auto& c : kCommands) std::fprintf(f, "  %-18s %s\n", c.name, c.help);
    std::fprintf(f, "\nbtfz COMMAND --help shows a command's options.\n");
}
}  // namespace

int main(int argc, char** argv) {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? btfz::cli::kUsage : 0;
    }
    if (!std::strcmp(argv[1], "--version")) {
        std::printf("btfz %s\n", BTFZ_VERSION_STRING);
        return 0;
    }
    if (!std::strcmp(argv[1], "help")) {  // btfz help [COMMAND [SUBCOMMAND]]
        if (argc < 3) {
            usage(stdout);
            return 0;
        }
        const Command* c = find(argv[2]);
        if (!c) {
            std::fprintf(stderr, "btfz help: unknown command '%s'\n\n", argv[2]);
            usage(stderr);
            return btfz::cli::kUsage;
        }
        return run(*c, help_argv(btfz::cmd::Argv(argv + 3, argv + argc)));
    }
    if (const Command* c = find(argv[1])) {
        const btfz::cmd::Argv args(argv + 2, argv + argc);
        // --help and --version anywhere before a `--` win over everything else on the line.
        for (const auto& a : args) {
            if (a == "--") break;
            if (a == "--version") {
                std::printf("btfz %s\n", BTFZ_VERSION_STRING);
                return 0;
            }
        }
        for (const auto& a : args) {
            if (a == "--") break;
            if (a == "-h" || a == "--help") return run(*c, help_argv(args));
        }
        return run(*c, args);
    }
    std::fprintf(stderr, "btfz: unknown command '%s'\n\n", argv[1]);
    usage(stderr);
    return btfz::cli::kUsage;
}
