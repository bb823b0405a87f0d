// Stub: replaced by the owning area.
#include "commands.hpp"
#include <cstdio>
namespace btfz::cmd {
int info(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int validate(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int plan(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
}
