// The readable description of the conformance suite (cases.txt) and how a case becomes bytes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace btfz::conformance {

struct Base {
    std::string name, kind;                    // kind: material | ensemble
    std::map<std::string, std::string> params;
};

struct Case {
    std::string name, base;
    std::vector<std::vector<std::string>> ops;  // each op: its words
    std::vector<int> expect;                    // issue ids that must be reported
    bool valid() const { return name.rfind("valid_", 0) == 0 || name.rfind("warning_", 0) == 0; }
    bool compressed = false;                    // set by build(): any zstd payload
    int line = 0;
};

struct Suite {
    std::vector<Base> bases;
    std::vector<Case> cases;
};

Suite parse_cases(const std::string& path);  // throws std::runtime_error naming the line
// Builds the bytes of one case; files_dir holds the files built before (external ensembles).
std::vector<uint8_t> build(const Suite& s, Case& c, const std::string& files_dir);

}  // namespace btfz::conformance
