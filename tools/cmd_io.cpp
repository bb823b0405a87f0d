// Stub: replaced by the owning area.
#include "commands.hpp"
#include <cstdio>
namespace btfz::cmd {
int export_image(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int import_sparsebtf(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int bench_sources(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
}
