// The validator (spec section "Validation") and its text and JSON reports.
#include "btfz/validate.hpp"

#include "decoder.hpp"
#include "json.hpp"
#include "btfz/layout.hpp"

namespace btfz {
namespace {
ValidationResult run(std::unique_ptr<Source> s, const ReadLimits& limits, const std::string& dir) {
    Decoder d(std::move(s), limits, true);
    try {
        d.open();
        if (d.hdr.kind == layout::kKindMaterial && d.external && !d.ens_name.empty()) {
            bool found = false;
            const std::vector<std::string> none;
            for (const auto& c : dir.empty() ? none : ensemble_candidates(dir, d.ens_name)) {
                std::unique_ptr<Reader> e;
                try {
                    e = Reader::open_file(c, limits);
                } catch (const std::exception&) {
                    continue;
                }
                if (!e->is_ensemble() || e->ensemble_hash() != d.ens_hash) continue;
                d.attach(e->ensemble(), d.ens_hash);
                found = true;
                break;
            }
            if (!found)
                d.rep.add(issue::kEnsembleNotFound, Severity::Warning, "ENSR", int64_t(d.chunks[d.ensr_chunk].offset),
                          "referenced ensemble " + hash_hex(d.ens_hash) + " (" + d.ens_name + ") is not in the file's folder: its dictionaries were not checked");
        }
        d.check_all_tiles();
        std::vector<ExtraChunk> extras;
        d.load_extras(extras);  // readers keep them, so their checksums count
        d.check_orthonormality();
    } catch (const Stop&) {
    }
    return ValidationResult{std::move(d.rep.messages)};
}
}  // namespace

bool ValidationResult::valid() const {
    for (const auto& m : messages)
        if (m.severity != Severity::Warning) return false;
    return true;
}

ValidationResult validate_file(const std::string& path, const ReadLimits& limits) {
    return run(open_file_source(path), limits, folder_of(path));
}
ValidationResult validate_memory(const uint8_t* data, size_t size, const ReadLimits& limits, const std::string& dir) {
    return run(memory_source(data, size), limits, dir);
}

const char* severity_name(Severity s) {
    return s == Severity::Fatal ? "fatal" : s == Severity::Error ? "error" : "warning";
}

std::string validation_text(const ValidationResult& r, const std::string& name) {
    size_t n[3] = {0, 0, 0};
    for (const auto& m : r.messages) ++n[int(m.severity)];
    std::string o = name + ": " + (r.valid() ? "valid" : "invalid") + " (" + std::to_string(n[2]) + " fatal, " + std::to_string(n[1]) +
                    " errors, " + std::to_string(n[0]) + " warnings)\n";
    for (const auto& m : r.messages) {
        o += std::string(severity_name(m.severity)) + " " + std::to_string(m.id) + " " + (m.chunk.empty() ? "file" : m.chunk) + " @" +
             (m.offset < 0 ? std::string("-") : std::to_string(m.offset)) + ": " + m.message + "\n";
    }
    return o;
}

std::string validation_json(const ValidationResult& r) {
    std::string o = std::string("{\"valid\": ") + (r.valid() ? "true" : "false") + ", \"messages\": [";
    for (size_t i = 0; i < r.messages.size(); ++i) {
        const Message& m = r.messages[i];
        o += i ? ",\n  " : "\n  ";
        o += "{\"id\": " + std::to_string(m.id) + ", \"severity\": \"" + severity_name(m.severity) + "\", \"chunk\": " + json::str(m.chunk) +
             ", \"offset\": " + (m.offset < 0 ? std::string("null") : std::to_string(m.offset)) + ", \"message\": " + json::str(m.message) + "}";
    }
    o += r.messages.empty() ? "]}\n" : "\n]}\n";
    return o;
}

}  // namespace btfz
