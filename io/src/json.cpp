// Recursive-descent JSON parser for the image-folder index.
#include "json.hpp"

#include "btfz/json_text.hpp"

#include <cstdio>
#include <cstdlib>

namespace btfz::io::json {
namespace {
struct Parser {
    const std::string& s;
    const std::string& what;
    size_t i = 0;
    int depth = 0;

    [[noreturn]] void fail(const std::string& m) const {
        throw std::runtime_error(what + ": JSON error at byte " + std::to_string(i) + ": " + m);
    }
    void ws() {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\n' || s[i] == '\r')) ++i;
    }
    bool lit(const char* w) {
        size_t n = 0;
        while (w[n]) ++n;
        if (s.compare(i, n, w) == 0) { i += n; return true; }
        return false;
    }
    static void utf8(std::string& o, unsigned cp) {
        if (cp < 0x80) o += char(cp);
        else if (cp < 0x800) { o += char(0xc0 | (cp >> 6)); o += char(0x80 | (cp & 0x3f)); }
        else { o += char(0xe0 | (cp >> 12)); o += char(0x80 | ((cp >> 6) & 0x3f)); o += char(0x80 | (cp & 0x3f)); }
    }
    std::string string() {
        if (s[i] != '"') fail("expected a string");
        ++i;
        std::string o;
        while (true) {
            if (i >= s.size()) fail("unterminated string");
            const char c = s[i++];
            if (c == '"') break;
            if (static_cast<unsigned char>(c) < 0x20) fail("control character in string");
            if (c != '\\') { o += c; continue; }
            if (i >= s.size()) fail("unterminated escape");
            const char e = s[i++];
            switch (e) {
                case '"': o += '"'; break;
                case '\\': o += '\\'; break;
                case '/': o += '/'; break;
                case 'b': o += '\b'; break;
                case 'f': o += '\f'; break;
                case 'n': o += '\n'; break;
                case 'r': o += '\r'; break;
                case 't': o += '\t'; break;
                case 'u': {
                    if (i + 4 > s.size()) fail("short \\u escape");
                    const std::string hex = s.substr(i, 4);
                    char* end = nullptr;
                    const unsigned cp = unsigned(std::strtoul(hex.c_str(), &end, 16));
                    if (end != hex.c_str() + 4) fail("bad \\u escape");
                    i += 4;
                    utf8(o, cp);
                    break;
                }
                default: fail(std::string("bad escape \\") + e);
            }
        }
        return o;
    }
    Value value() {
        if (++depth > 64) fail("nesting too deep");
        ws();
        if (i >= s.size()) fail("unexpected end of text");
        Value v;
        const char c = s[i];
        if (c == '{') {
            v.type = Value::Object;
            ++i; ws();
            if (i < s.size() && s[i] == '}') { ++i; }
            else
                while (true) {
                    ws();
                    if (i >= s.size()) fail("unterminated object");
                    std::string k = string();
                    ws();
                    if (i >= s.size() || s[i] != ':') fail("expected ':'");
                    ++i;
                    for (const auto& kv : v.obj)
                        if (kv.first == k) fail("duplicate key '" + k + "'");
                    v.obj.emplace_back(std::move(k), value());
                    ws();
                    if (i < s.size() && s[i] == ',') { ++i; continue; }
                    if (i < s.size() && s[i] == '}') { ++i; break; }
                    fail("expected ',' or '}'");
                }
        } else if (c == '[') {
            v.type = Value::Array;
            ++i; ws();
            if (i < s.size() && s[i] == ']') { ++i; }
            else
                while (true) {
                    v.arr.push_back(value());
                    ws();
                    if (i < s.size() && s[i] == ',') { ++i; continue; }
                    if (i < s.size() && s[i] == ']') { ++i; break; }
                    fail("expected ',' or ']'");
                }
        } else if (c == '"') {
            v.type = Value::String;
            v.str = string();
        } else if (lit("true")) { v.type = Value::Bool; v.b = true; }
        else if (lit("false")) { v.type = Value::Bool; }
        else if (lit("null")) { v.type = Value::Null; }
        else if (c == '-' || (c >= '0' && c <= '9')) {
            const char* start = s.c_str() + i;
            char* end = nullptr;
            v.type = Value::Number;
            v.num = std::strtod(start, &end);
            if (end == start) fail("bad number");
            i += size_t(end - start);
        } else {
            fail(std::string("unexpected character '") + c + "'");
        }
        --depth;
        return v;
    }
};
}  // namespace

Value parse(const std::string& text, const std::string& what) {
    Parser p{text, what};
    Value v = p.value();
    p.ws();
    if (p.i != text.size()) p.fail("trailing characters after the JSON value");
    return v;
}

std::string quote(const std::string& s) { return btfz::json::str(s); }

}  // namespace btfz::io::json
