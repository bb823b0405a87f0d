// Parameter checks and value grammar shared by every front end (pipeline/params.hpp).
#include "btfz/pipeline/params.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace btfz::pipeline {

namespace {

std::string num(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

std::string p(const char* name) { return std::string("{") + name + "}"; }

}  // namespace

std::string render_params(const std::string& t, bool as_flags) {
    std::string out;
    for (size_t i = 0; i < t.size(); ++i) {
        const size_t close = t[i] == '{' ? t.find('}', i) : std::string::npos;
        if (close == std::string::npos) {
            out += t[i];
            continue;
        }
        std::string name = t.substr(i + 1, close - i - 1);
        if (as_flags) {
            for (char& c : name)
                if (c == '_') c = '-';
            name = "--" + name;
        }
        out += name;
        i = close;
    }
    return out;
}

ParamError::ParamError(std::string param, std::string message)
    : std::invalid_argument(render_params(message, false)), param_(std::move(param)), template_(std::move(message)) {}

std::string ParamError::cli_message() const { return render_params(template_, true); }

void check_range(const char* name, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi) || !std::isfinite(v))
        throw ParamError(name, p(name) + " " + num(v) + " must be " + num(lo) + ".." + num(hi));
}

void check_positive(const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v)) throw ParamError(name, p(name) + " " + num(v) + " must be a finite number > 0");
}

void check_nonnegative(const char* name, double v) {
    if (!(v >= 0) || !std::isfinite(v)) throw ParamError(name, p(name) + " " + num(v) + " must be a finite number >= 0");
}

void check_tau(const char* name, uint64_t tau) {
    if (tau < kTauMin || tau > kTauMax)
        throw ParamError(name, p(name) + " " + std::to_string(tau) + " must be " + std::to_string(kTauMin) + ".." +
                                   std::to_string(kTauMax));
}

void check_K(const char* name, uint64_t K) {
    if (K < kKMin || K > kKMax)
        throw ParamError(name, p(name) + " " + std::to_string(K) + " must be " + std::to_string(kKMin) + ".." +
                                   std::to_string(kKMax) + " (dictionaries per channel)");
}

std::array<uint32_t, 2> parse_pair(const char* name, const std::string& v, uint32_t max) {
    const auto bad = [&] {
        return ParamError(name, p(name) + " '" + v + "': expected AxB with integers 1.." + std::to_string(max));
    };
    const size_t x = v.find('x');
    if (x == std::string::npos || x == 0 || x + 1 == v.size()) throw bad();
    std::array<uint32_t, 2> out{};
    for (int i = 0; i < 2; ++i) {
        const std::string part = i == 0 ? v.substr(0, x) : v.substr(x + 1);
        if (part.find_first_not_of("0123456789") != std::string::npos || part.size() > 10) throw bad();
        const unsigned long long n = std::strtoull(part.c_str(), nullptr, 10);
        if (n < 1 || n > max) throw bad();
        out[i] = uint32_t(n);
    }
    return out;
}

Shape parse_shape(const char* name, const std::string& v) {
    const auto parts = split(v, 'x');
    const auto bad = [&](const std::string& why) {
        return ParamError(name, p(name) + " '" + v + "': expected M1xM2xNLxNV, e.g. 10x10x151x151" + why);
    };
    if (parts.size() != 4) throw bad("");
    uint32_t d[4];
    for (int i = 0; i < 4; ++i) {
        if (parts[i].empty() || parts[i].size() > 6 || parts[i].find_first_not_of("0123456789") != std::string::npos)
            throw bad("");
        const unsigned long n = std::strtoul(parts[i].c_str(), nullptr, 10);
        if (n < 1 || n > 65536) throw bad(" (each 1..65536)");
        d[i] = uint32_t(n);
    }
    const Shape s{d[0], d[1], d[2], d[3]};
    if (s.size() >= kMaxShapeSize) throw bad(" with fewer than 2^24 elements");
    return s;
}

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::string cur;
    for (char ch : s) {
        if (ch == sep) {
            out.push_back(cur);
            cur.clear();
        } else {
            cur += ch;
        }
    }
    out.push_back(cur);
    return out;
}

std::string parse_channels(const char* name, const std::string& v, const std::string& allowed) {
    std::vector<std::string> items = v.find(',') != std::string::npos ? split(v, ',') : std::vector<std::string>{};
    if (items.empty())
        for (char c : v) items.push_back(std::string(1, c));
    std::string out;
    for (const auto& c : items) {
        if (c.size() != 1 || allowed.find(c[0]) == std::string::npos)
            throw ParamError(name, p(name) + ": '" + c + "' is not one of " + allowed);
        if (out.find(c[0]) != std::string::npos) throw ParamError(name, p(name) + ": " + c + " is given twice");
        out += c[0];
    }
    if (out.empty()) throw ParamError(name, p(name) + " is empty");
    return out;
}

long long parse_int(const char* name, const std::string& s) {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (s.empty() || *end != '\0' || errno != 0) throw ParamError(name, p(name) + ": '" + s + "' is not an integer");
    return v;
}

double parse_number(const char* name, const std::string& s) {
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0') throw ParamError(name, p(name) + ": '" + s + "' is not a number");
    return v;
}

std::vector<uint32_t> parse_taus(const char* name, const std::string& v, size_t count) {
    const auto items = split(v, ',');
    if (items.size() != 1 && items.size() != count)
        throw ParamError(name, p(name) + " '" + v + "': expected one value or one per channel (" +
                                   std::to_string(count) + ")");
    std::vector<uint32_t> out;
    for (const auto& t : items) {
        const long long x = parse_int(name, t);
        if (x < 0) throw ParamError(name, p(name) + " " + t + " must be " + std::to_string(kTauMin) + ".." + std::to_string(kTauMax));
        check_tau(name, uint64_t(x));
        out.push_back(uint32_t(x));
    }
    if (out.size() == 1) out.assign(count, out[0]);
    return out;
}

std::vector<uint32_t> parse_joint_ranks(const char* name, const std::string& v, size_t count) {
    const auto items = split(v, ',');
    if (count && items.size() != 1 && items.size() != count)
        throw ParamError(name, p(name) + " '" + v + "': expected one value or one per channel (" + std::to_string(count) +
                                   "), e.g. 128 or 128,0,0");
    std::vector<uint32_t> out;
    for (const auto& t : items) {
        const long long x = parse_int(name, t);
        if (x < 0 || x > (1ll << 24))
            throw ParamError(name, p(name) + " " + t + " must be 0 (separable) or a joint rank 1..nL*nV");
        out.push_back(uint32_t(x));
    }
    if (count && out.size() == 1) out.assign(count, out[0]);
    return out;
}

}  // namespace btfz::pipeline
