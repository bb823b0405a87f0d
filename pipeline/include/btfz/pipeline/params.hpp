// Parameters of the pipelines, checked in one place with one set of rules.
//
// Every parameter has one name (snake_case: "tau", "budget_latents"): the pipelines' Params
// structs use it, the Python module takes it as a keyword, and the command line spells it as a
// flag ("--tau", "--budget-latents"). A bad value throws ParamError, whose message is a template
// naming parameters as {name}; what() renders them as names, cli_message() as flags.
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "btfz/layout.hpp"
#include "btfz/model.hpp"

namespace btfz::pipeline {

// Ranges defined once. tau and K follow the format's field widths (spec 6.1, 6.6).
constexpr uint32_t kTauMin = 1, kTauMax = layout::kMaxTau;  // counts are two bytes
constexpr uint32_t kKMin = 1, kKMax = layout::kMaxK;        // membership is one byte
constexpr uint32_t kPatchMax = 64;                          // patch side, texels
constexpr uint32_t kTileMax = 4096;                         // tile side, patches
constexpr uint64_t kMaxShapeSize = layout::kMaxShapeSize;   // m1 m2 nL nV < 2^24 (3-byte locations)

class ParamError : public std::invalid_argument {
public:
    // `message` names parameters as {name}, e.g. "{tau} 70000 must be 1..65535".
    ParamError(std::string param, std::string message);
    const std::string& param() const { return param_; }
    const std::string& message_template() const { return template_; }
    // The message with parameters as "--flag-names" (the command line's spelling).
    std::string cli_message() const;

private:
    std::string param_, template_;
};

// "{a} and {b}" -> "a and b" (names) or "--a and --b" (flags; '_' -> '-').
std::string render_params(const std::string& message_template, bool as_flags);

// Checks that throw ParamError naming `name`.
void check_range(const char* name, double v, double lo, double hi);       // finite, lo <= v <= hi
void check_positive(const char* name, double v);                          // finite, > 0
void check_nonnegative(const char* name, double v);                       // finite, >= 0
void check_tau(const char* name, uint64_t tau);                           // kTauMin..kTauMax
void check_K(const char* name, uint64_t K);                               // kKMin..kKMax

// The grammar of values shared by the command line and any other front end.
// "AxB" with 1 <= A, B <= max.
std::array<uint32_t, 2> parse_pair(const char* name, const std::string& v, uint32_t max);
// "M1xM2xNLxNV" (a data point's shape), each 1..65536, m1 m2 nL nV below kMaxShapeSize.
Shape parse_shape(const char* name, const std::string& v);
// "a,b,c" split on sep (empty items kept, so "1,,2" is three items).
std::vector<std::string> split(const std::string& s, char sep);
// Channel list "Y,U,V" (or "YUV"): distinct letters among `allowed`, in the given order.
std::string parse_channels(const char* name, const std::string& v, const std::string& allowed = "YUV");
// One integer or one per channel: "64" or "885,64,64" -> `count` values, each checked by check_tau.
std::vector<uint32_t> parse_taus(const char* name, const std::string& v, size_t count);
// The dictionary kind per channel in the same grammar: "128" or "128,0,0" -> `count` values (count
// 0: as many as given), each 0 (separable) or a joint rank 1..2^24 (the upper bound nL*nV is checked
// where the inputs are known). ParamError(name) otherwise.
std::vector<uint32_t> parse_joint_ranks(const char* name, const std::string& v, size_t count);
// Integers and numbers, whole string, with the parameter named on failure.
long long parse_int(const char* name, const std::string& v);
double parse_number(const char* name, const std::string& v);

}  // namespace btfz::pipeline
