// Is a text one JSON value (RFC 8259)? For `btfz info --json`, which writes a material's settings
// and an ensemble's training metadata as JSON values when they are JSON and as strings otherwise,
// so a damaged or non-JSON text still gives valid output. Format has no JSON parser of its own (the
// io library's is out of reach here), and it needs none: only the grammar is checked, nothing is
// built. Strings must be valid UTF-8 without control characters; nesting is bounded (kMaxDepth) so
// a hostile file cannot exhaust the stack.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "btfz/json_text.hpp"

namespace btfz::json {

class Validator {
public:
    static constexpr int kMaxDepth = 256;

    explicit Validator(const std::string& s) : p_(s.data()), end_(s.data() + s.size()) {}

    // One value, surrounded by optional whitespace, and nothing else.
    bool run() {
        ws();
        if (!value(0)) return false;
        ws();
        return p_ == end_;
    }

private:
    const char* p_;
    const char* end_;

    bool at_end() const { return p_ == end_; }
    char peek() const { return *p_; }
    void ws() {
        while (!at_end() && (peek() == ' ' || peek() == '\t' || peek() == '\n' || peek() == '\r')) ++p_;
    }
    bool literal(const char* word) {
        for (; *word; ++word, ++p_)
            if (at_end() || peek() != *word) return false;
        return true;
    }
    static bool digit(char c) { return c >= '0' && c <= '9'; }
    static bool hex(char c) { return digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F'); }

    bool value(int depth) {
        if (at_end()) return false;
        switch (peek()) {
            case '{': return object(depth + 1);
            case '[': return array(depth + 1);
            case '"': return string();
            case 't': return literal("true");
            case 'f': return literal("false");
            case 'n': return literal("null");
            default: return number();
        }
    }
    bool object(int depth) {
        if (depth > kMaxDepth) return false;
        ++p_;
        ws();
        if (!at_end() && peek() == '}') return ++p_, true;
        for (;;) {
            ws();
            if (at_end() || peek() != '"' || !string()) return false;
            ws();
            if (at_end() || peek() != ':') return false;
            ++p_;
            ws();
            if (!value(depth)) return false;
            ws();
            if (at_end()) return false;
            if (peek() == '}') return ++p_, true;
            if (peek() != ',') return false;
            ++p_;
        }
    }
    bool array(int depth) {
        if (depth > kMaxDepth) return false;
        ++p_;
        ws();
        if (!at_end() && peek() == ']') return ++p_, true;
        for (;;) {
            ws();
            if (!value(depth)) return false;
            ws();
            if (at_end()) return false;
            if (peek() == ']') return ++p_, true;
            if (peek() != ',') return false;
            ++p_;
        }
    }
    // -? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?
    bool number() {
        if (!at_end() && peek() == '-') ++p_;
        if (at_end() || !digit(peek())) return false;
        if (peek() == '0') ++p_;
        else
            while (!at_end() && digit(peek())) ++p_;
        if (!at_end() && peek() == '.') {
            ++p_;
            if (at_end() || !digit(peek())) return false;
            while (!at_end() && digit(peek())) ++p_;
        }
        if (!at_end() && (peek() == 'e' || peek() == 'E')) {
            ++p_;
            if (!at_end() && (peek() == '+' || peek() == '-')) ++p_;
            if (at_end() || !digit(peek())) return false;
            while (!at_end() && digit(peek())) ++p_;
        }
        return true;
    }
    bool string() {
        ++p_;  // the opening quote
        while (!at_end()) {
            const uint8_t c = uint8_t(peek());
            if (c == '"') return ++p_, true;
            if (c < 0x20) return false;
            if (c == '\\') {
                ++p_;
                if (at_end()) return false;
                const char e = peek();
                ++p_;
                if (e == 'u') {
                    for (int k = 0; k < 4; ++k, ++p_)
                        if (at_end() || !hex(peek())) return false;
                } else if (e != '"' && e != '\\' && e != '/' && e != 'b' && e != 'f' && e != 'n' && e != 'r' && e != 't') {
                    return false;
                }
                continue;
            }
            if (c < 0x80) { ++p_; continue; }
            if (!utf8_sequence()) return false;
        }
        return false;  // no closing quote
    }
    // One well-formed multi-byte UTF-8 sequence (no overlong forms, surrogates or code points
    // above U+10FFFF), as RFC 3629 defines it.
    bool utf8_sequence() {
        const uint8_t c = uint8_t(peek());
        size_t len;
        uint32_t cp;
        if (c >= 0xC2 && c <= 0xDF) len = 2, cp = c & 0x1F;
        else if (c >= 0xE0 && c <= 0xEF) len = 3, cp = c & 0x0F;
        else if (c >= 0xF0 && c <= 0xF4) len = 4, cp = c & 0x07;
        else return false;
        if (size_t(end_ - p_) < len) return false;
        for (size_t k = 1; k < len; ++k) {
            const uint8_t t = uint8_t(p_[k]);
            if ((t & 0xC0) != 0x80) return false;
            cp = (cp << 6) | (t & 0x3F);
        }
        if ((len == 3 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF))) return false;
        p_ += len;
        return true;
    }
};

inline bool valid(const std::string& text) { return Validator(text).run(); }

// The text as it stands when it is one JSON value (outer whitespace dropped), else a JSON string
// literal of it (invalid UTF-8 replaced by U+FFFD, as json::str does).
inline std::string value_or_string(const std::string& text) {
    if (!valid(text)) return str(text);
    const size_t a = text.find_first_not_of(" \t\r\n"), b = text.find_last_not_of(" \t\r\n");
    return text.substr(a, b - a + 1);
}

}  // namespace btfz::json
