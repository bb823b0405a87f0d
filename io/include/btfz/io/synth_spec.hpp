// Parsing of "synth:PRESET[,size=64|64x48][,sampling=ubo2014|small|rings:N][,seed=S]".
#pragma once

#include <string>
#include <vector>

#include "btfz/io/synthetic.hpp"

namespace btfz::io {

// Throws std::runtime_error naming the offending key or value.
SynthParams parse_synth_spec(const std::string& spec);

// A direction set by name: "ubo2014" (151), "small" (25), "rings:N" (1 + 3N(N-1) on N rings up to
// 75 degrees, 2 <= N <= 12).
std::vector<Direction> named_directions(const std::string& name);

}  // namespace btfz::io
