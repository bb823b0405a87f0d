// Minimal JSON text output helpers for the info and validate reports.
#pragma once

#include <cstdio>
#include <string>

namespace btfz::json {

inline std::string str(const std::string& s) {
    std::string o = "\"";
    for (unsigned char c : s) {
        if (c == '"') o += "\\\"";
        else if (c == '\\') o += "\\\\";
        else if (c == '\n') o += "\\n";
        else if (c == '\t') o += "\\t";
        else if (c < 0x20) { char b[8]; std::snprintf(b, sizeof b, "\\u%04x", c); o += b; }
        else o += char(c);
    }
    return o + "\"";
}
// Shortest text that reads back as the same float.
inline std::string num(double v) {
    char b[32];
    for (int p = 6; p <= 17; ++p) {
        std::snprintf(b, sizeof b, "%.*g", p, v);
        if (float(std::strtod(b, nullptr)) == float(v)) break;
    }
    return b;
}

}  // namespace btfz::json
