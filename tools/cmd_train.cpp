// Stub: replaced by the owning area.
#include "commands.hpp"
#include <cstdio>
namespace btfz::cmd {
int train(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
int bench_train(const Argv&) { std::fprintf(stderr, "not implemented yet\n"); return 4; }
}
