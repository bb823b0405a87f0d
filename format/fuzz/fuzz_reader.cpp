// libFuzzer target: the reader, the validator and info on arbitrary bytes. Any crash, sanitizer
// report, leak or exception other than FormatError is a bug (spec section 5.7).
#include <cstddef>
#include <cstdint>

#include "btfz/evaluate.hpp"
#include "btfz/format.hpp"
#include "btfz/info.hpp"
#include "btfz/validate.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    btfz::ReadLimits lim;
    lim.max_chunk_bytes = 64u << 20;
    lim.max_total_bytes = 256u << 20;
    lim.max_chunks = 1u << 16;
    try {
        const btfz::Material m = btfz::read_material_memory(data, size, lim);
        // Whatever the reader accepts must be safe to evaluate.
        const btfz::Evaluator ev(m);
        float rgb[3];
        ev.rgb(m.width - 1, m.height - 1, uint32_t(m.lights.size() - 1), uint32_t(m.views.size() - 1), rgb);
        ev.rgb_at(0, 0, btfz::Direction{0.3f, 1.f}, btfz::Direction{0.1f, -2.f}, rgb);
    } catch (const btfz::FormatError&) {
    }
    try {
        (void)btfz::read_ensemble_memory(data, size, lim);
    } catch (const btfz::FormatError&) {
    }
    (void)btfz::validate_memory(data, size, lim);
    try {
        (void)btfz::info_json_memory(data, size, lim);
    } catch (const btfz::FormatError&) {
    }
    return 0;
}
