// JSON text output, one implementation for every report btfz writes (info, validate, compress,
// train, compare, benchmarks): string literals with the escapes RFC 8259 requires, valid UTF-8,
// and numbers as the shortest text that reads back as the same float (null where JSON has none).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace btfz::json {

// Valid UTF-8: each byte that does not start a well-formed sequence becomes U+FFFD, so reports on
// damaged files stay readable text.
inline std::string utf8_clean(const std::string& s) {
    std::string o;
    size_t i = 0;
    while (i < s.size()) {
        const uint8_t c = uint8_t(s[i]);
        const size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        bool ok = len > 0 && i + len <= s.size();
        for (size_t k = 1; ok && k < len; ++k) ok = (uint8_t(s[i + k]) & 0xC0) == 0x80;
        if (ok) {
            o.append(s, i, len);
            i += len;
        } else {
            o += "\xEF\xBF\xBD";
            ++i;
        }
    }
    return o;
}

// The characters of a JSON string literal, without the quotes.
inline std::string escape(const std::string& raw) {
    const std::string s = utf8_clean(raw);
    std::string o;
    for (unsigned char c : s) {
        if (c == '"') o += "\\\"";
        else if (c == '\\') o += "\\\\";
        else if (c == '\n') o += "\\n";
        else if (c == '\r') o += "\\r";
        else if (c == '\t') o += "\\t";
        else if (c < 0x20) { char b[8]; std::snprintf(b, sizeof b, "\\u%04x", c); o += b; }
        else o += char(c);
    }
    return o;
}

// A JSON string literal, quotes included.
inline std::string str(const std::string& raw) { return "\"" + escape(raw) + "\""; }

// Shortest text that reads back as the same float; "null" for NaN and infinities.
inline std::string num(double v) {
    if (!std::isfinite(v)) return "null";
    char b[32];
    for (int p = 6; p <= 17; ++p) {
        std::snprintf(b, sizeof b, "%.*g", p, v);
        if (float(std::strtod(b, nullptr)) == float(v)) break;
    }
    return b;
}

}  // namespace btfz::json
