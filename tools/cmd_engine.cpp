// Stub: replaced by the owning area.
#include "commands.hpp"
#include <cstdio>
namespace btfz::cmd {
int devices(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int compress(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int bench(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int render(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
}
