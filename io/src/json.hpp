// A small JSON reader for the image-folder index (RFC 8259; \u escapes of the basic plane are decoded
// to UTF-8, surrogate pairs are not joined). Errors name the byte offset.
#pragma once

#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace btfz::io::json {

struct Value {
    enum Type { Null, Bool, Number, String, Array, Object } type = Null;
    bool b = false;
    double num = 0;
    std::string str;
    std::vector<Value> arr;
    std::vector<std::pair<std::string, Value>> obj;  // in file order

    const Value* find(const std::string& key) const {
        for (const auto& kv : obj)
            if (kv.first == key) return &kv.second;
        return nullptr;
    }
};

// Throws std::runtime_error("<what>: JSON error at byte N: ...").
Value parse(const std::string& text, const std::string& what);

// Writes a string literal with the escapes JSON requires.
std::string quote(const std::string& s);

}  // namespace btfz::io::json
