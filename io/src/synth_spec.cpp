// Command-line form of a synthetic source.
#include "btfz/io/synth_spec.hpp"

#include <cstdlib>
#include <stdexcept>

#include "btfz/io/directions.hpp"

namespace btfz::io {
namespace {
[[noreturn]] void bad(const std::string& spec, const std::string& what) {
    throw std::runtime_error("source '" + spec + "': " + what);
}
bool parse_u64(const std::string& s, uint64_t& v) {
    if (s.empty() || s.size() > 19) return false;
    v = 0;
    for (char c : s) {
        if (c < '0' || c > '9') return false;
        v = v * 10 + uint64_t(c - '0');
    }
    return true;
}
}  // namespace

std::vector<Direction> named_directions(const std::string& name) {
    if (name == "ubo2014") return ubo2014_directions();
    if (name == "small") return small_directions();
    uint64_t n = 0;
    if (name.rfind("rings:", 0) == 0 && parse_u64(name.substr(6), n) && n >= 2 && n <= 12) {
        std::vector<Ring> rings{{0, 1, 0}};
        for (uint64_t i = 1; i < n; ++i) rings.push_back({75.0 * double(i) / double(n - 1), int(6 * i), i % 2 ? 30.0 / double(i) : 0.0});
        return ring_directions(rings);
    }
    throw std::runtime_error("unknown sampling '" + name + "' (known: ubo2014, small, rings:N with 2 <= N <= 12)");
}

SynthParams parse_synth_spec(const std::string& spec) {
    if (spec.rfind("synth:", 0) != 0) bad(spec, "not a synth: source");
    std::vector<std::string> parts;
    std::string rest = spec.substr(6);
    for (size_t a = 0;;) {
        const size_t b = rest.find(',', a);
        parts.push_back(rest.substr(a, b == std::string::npos ? std::string::npos : b - a));
        if (b == std::string::npos) break;
        a = b + 1;
    }
    SynthParams p;
    p.preset = parts[0];
    if (p.preset.empty()) bad(spec, "missing preset name after 'synth:'");
    std::string sampling = "small";
    for (size_t i = 1; i < parts.size(); ++i) {
        const size_t eq = parts[i].find('=');
        if (eq == std::string::npos) bad(spec, "'" + parts[i] + "' is not key=value");
        const std::string key = parts[i].substr(0, eq), value = parts[i].substr(eq + 1);
        if (key == "size") {
            const size_t x = value.find('x');
            uint64_t w = 0, h = 0;
            const bool ok = x == std::string::npos ? parse_u64(value, w) && (h = w, true)
                                                   : parse_u64(value.substr(0, x), w) && parse_u64(value.substr(x + 1), h);
            if (!ok || w == 0 || h == 0 || w > 65536 || h > 65536)
                bad(spec, "key 'size': '" + value + "' is not N or WxH with 1 <= N <= 65536");
            p.width = uint32_t(w);
            p.height = uint32_t(h);
        } else if (key == "sampling") {
            sampling = value;
        } else if (key == "seed") {
            if (!parse_u64(value, p.seed)) bad(spec, "key 'seed': '" + value + "' is not a non-negative integer");
        } else if (key == "scale") {
            char* end = nullptr;
            const double v = value.empty() ? 0 : std::strtod(value.c_str(), &end);
            if (value.empty() || *end != '\0' || !(v >= kSynthScaleMin && v <= kSynthScaleMax))
                bad(spec, "key 'scale': '" + value + "' is not a number in [0.25, 16]");
            p.scale = v;
        } else {
            bad(spec, "unknown key '" + key + "' (known: size, sampling, seed, scale)");
        }
    }
    try {
        p.lights = p.views = named_directions(sampling);
    } catch (const std::exception& e) {
        bad(spec, std::string("key 'sampling': ") + e.what());
    }
    bool known = false;
    for (const auto& n : synthetic_presets()) known |= n == p.preset;
    if (!known) {
        std::string list;
        for (const auto& n : synthetic_presets()) list += (list.empty() ? "" : ", ") + n;
        bad(spec, "unknown preset '" + p.preset + "' (known: " + list + ")");
    }
    return p;
}

}  // namespace btfz::io
