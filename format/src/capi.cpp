// The C API of btfz.h over the C++ reader and evaluator; no exception crosses it.
#include "btfz/btfz.h"
#include "btfz/gpu_layout.hpp"

#include <array>
#include <memory>
#include <new>
#include <string>

#include "btfz/evaluate.hpp"
#include "btfz/half.hpp"
#include "btfz/reader.hpp"
#include "bytes.hpp"
#include "decoder.hpp"

struct btfz_file {
    btfz::Material m;
    std::unique_ptr<btfz::Evaluator> ev;
    btfz_info info{};
    // Per channel: membership, counts, locations, values, first (btfz.h stream order).
    std::vector<std::array<std::vector<uint8_t>, 5>> streams;
    std::vector<std::vector<uint16_t>> dicts;
    std::vector<uint32_t> gpu_words;  // pack_gpu_material, built on first request
};

namespace {
thread_local std::string g_error;

int fail(int code, const std::string& msg) {
    g_error = msg;
    return code;
}

int code_of(btfz::ErrorKind k) {
    switch (k) {
        case btfz::ErrorKind::BadHeader: return BTFZ_ERROR_HEADER;
        case btfz::ErrorKind::Version: return BTFZ_ERROR_VERSION;
        case btfz::ErrorKind::Truncated: return BTFZ_ERROR_TRUNCATED;
        case btfz::ErrorKind::Limits: return BTFZ_ERROR_LIMITS;
        case btfz::ErrorKind::Unsupported: return BTFZ_ERROR_UNSUPPORTED;
        case btfz::ErrorKind::MissingEnsemble: return BTFZ_ERROR_ENSEMBLE;
        default: return BTFZ_ERROR_CORRUPT;
    }
}

btfz::ReadLimits limits_of(const btfz_limits* l) {
    btfz::ReadLimits r;
    if (l) {
        r.max_chunk_bytes = l->max_chunk_bytes;
        r.max_total_bytes = l->max_total_bytes;
        r.max_chunks = l->max_chunks;
    }
    return r;
}

// Runs f, turning every exception into a return code and a message.
template <class F>
int guarded(F&& f) {
    try {
        g_error.clear();
        return f();
    } catch (const btfz::FormatError& e) {
        return fail(code_of(e.kind), e.what());
    } catch (const btfz::IoError& e) {
        return fail(BTFZ_ERROR_IO, e.what());
    } catch (const std::bad_alloc&) {
        return fail(BTFZ_ERROR_MEMORY, "out of memory");
    } catch (const std::out_of_range& e) {
        return fail(BTFZ_ERROR_ARGUMENT, e.what());
    } catch (const std::exception& e) {
        return fail(BTFZ_ERROR_CORRUPT, e.what());
    }
}

int finish_open(std::unique_ptr<btfz::Reader> r, btfz_file** out) {
    if (!r->is_material()) return fail(BTFZ_ERROR_CORRUPT, "an ensemble file, expected a material");
    auto f = std::make_unique<btfz_file>();
    f->m = r->read_all();
    const btfz::Material& m = f->m;
    f->info = btfz_info{m.width, m.height, m.m1, m.m2, m.patches_x(), m.patches_y(), r->tile_patches_x(), r->tile_patches_y(),
                        r->tiles_x(), r->tiles_y(), uint32_t(m.lights.size()), uint32_t(m.views.size()), m.K,
                        uint32_t(m.channels.size()),
                        (m.pre.log ? 1u : 0u) | (m.pre.yuv ? 2u : 0u) | (m.pre.normalize ? 4u : 0u), m.pre.log_epsilon};
    for (const auto& ch : m.channels) {
        std::array<std::vector<uint8_t>, 5> s;
        s[0] = ch.membership;
        s[1].resize(ch.counts.size() * 2);
        for (size_t i = 0; i < ch.counts.size(); ++i) btfz::bytes::set_u16(&s[1][2 * i], ch.counts[i]);
        s[2].resize(ch.locations.size() * 3);
        for (size_t i = 0; i < ch.locations.size(); ++i) btfz::bytes::set_u24(&s[2][3 * i], ch.locations[i]);
        s[3].resize(ch.values.size() * 2);
        for (size_t i = 0; i < ch.values.size(); ++i) btfz::bytes::set_u16(&s[3][2 * i], ch.values[i]);
        if (ch.locations.size() <= 0xFFFFFFFFull) {
            s[4].resize((ch.counts.size() + 1) * 4);
            uint32_t first = 0;
            for (size_t i = 0; i <= ch.counts.size(); ++i) {
                btfz::bytes::set_u32(&s[4][4 * i], first);
                if (i < ch.counts.size()) first += ch.counts[i];
            }
        }
        f->streams.push_back(std::move(s));
        std::vector<uint16_t> d;
        for (int j = 0; j < 4; ++j)
            for (float x : ch.ensemble.mode[j]) d.push_back(btfz::float_to_half(x));  // exact: the values came from fp16
        f->dicts.push_back(std::move(d));
    }
    f->ev = std::make_unique<btfz::Evaluator>(f->m);
    *out = f.release();
    return BTFZ_OK;
}

bool bad_texel(const btfz_file* f, uint32_t x, uint32_t y) { return x >= f->info.width || y >= f->info.height; }
}  // namespace

extern "C" {

int btfz_open_file(const char* path, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!path) return fail(BTFZ_ERROR_ARGUMENT, "path is NULL");
    return guarded([&] {
        auto r = btfz::Reader::open_file(path, limits_of(limits));
        if (r->has_external_ensemble()) {
            // Same rule as btfz::read_material: the ENSR name first, then the folder.
            for (const auto& c : btfz::ensemble_candidates(btfz::folder_of(path), r->external_ensemble_name())) {
                try {
                    auto e = btfz::Reader::open_file(c, limits_of(limits));
                    if (e->is_ensemble() && e->ensemble_hash() == r->external_ensemble_hash()) {
                        r->attach_ensemble(e->ensemble(), e->ensemble_hash());
                        break;
                    }
                } catch (const btfz::FormatError&) {
                } catch (const btfz::IoError&) {
                }
            }
        }
        return finish_open(std::move(r), out);
    });
}

int btfz_open_memory(const void* data, size_t size, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!data && size) return fail(BTFZ_ERROR_ARGUMENT, "data is NULL");
    static const uint8_t empty = 0;
    return guarded([&] {
        return finish_open(btfz::Reader::open_memory(data ? static_cast<const uint8_t*>(data) : &empty, size, limits_of(limits)), out);
    });
}

int btfz_open_callback(btfz_read_fn read, void* user, uint64_t size, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!read) return fail(BTFZ_ERROR_ARGUMENT, "read is NULL");
    return guarded([&] {
        auto cb = [read, user](uint64_t off, void* dst, size_t n) { return size_t(read(user, off, dst, n)); };
        return finish_open(btfz::Reader::open_callback(cb, size, limits_of(limits)), out);
    });
}

void btfz_close(btfz_file* file) { delete file; }

const char* btfz_error_message(void) { return g_error.c_str(); }

const char* btfz_version(void) { return BTFZ_VERSION; }

int btfz_c_api_version(void) { return BTFZ_C_API_VERSION; }

const char* btfz_result_name(int code) {
    switch (code) {
        case BTFZ_OK: return "BTFZ_OK";
        case BTFZ_ERROR_HEADER: return "BTFZ_ERROR_HEADER";
        case BTFZ_ERROR_VERSION: return "BTFZ_ERROR_VERSION";
        case BTFZ_ERROR_TRUNCATED: return "BTFZ_ERROR_TRUNCATED";
        case BTFZ_ERROR_CORRUPT: return "BTFZ_ERROR_CORRUPT";
        case BTFZ_ERROR_LIMITS: return "BTFZ_ERROR_LIMITS";
        case BTFZ_ERROR_UNSUPPORTED: return "BTFZ_ERROR_UNSUPPORTED";
        case BTFZ_ERROR_ENSEMBLE: return "BTFZ_ERROR_ENSEMBLE";
        case BTFZ_ERROR_IO: return "BTFZ_ERROR_IO";
        case BTFZ_ERROR_ARGUMENT: return "BTFZ_ERROR_ARGUMENT";
        case BTFZ_ERROR_MEMORY: return "BTFZ_ERROR_MEMORY";
        default: return "unknown";
    }
}

int btfz_get_info(const btfz_file* f, btfz_info* info) {
    if (!f || !info) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    *info = f->info;
    return BTFZ_OK;
}

int btfz_get_direction(const btfz_file* f, int table, uint32_t index, float* theta, float* phi) {
    if (!f || !theta || !phi || (table != 0 && table != 1)) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument or table not 0/1");
    const auto& t = table ? f->m.views : f->m.lights;
    if (index >= t.size()) return fail(BTFZ_ERROR_ARGUMENT, "direction index out of range");
    *theta = t[index].theta;
    *phi = t[index].phi;
    return BTFZ_OK;
}

int btfz_get_channel(const btfz_file* f, uint32_t channel, btfz_channel_info* info) {
    if (!f || !info) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->m.channels.size()) return fail(BTFZ_ERROR_ARGUMENT, "channel out of range");
    const auto& ch = f->m.channels[channel];
    *info = btfz_channel_info{ch.name, ch.tau, ch.epsilon, uint64_t(ch.locations.size())};
    return BTFZ_OK;
}

int btfz_eval_sampled(const btfz_file* f, uint32_t x, uint32_t y, uint32_t l, uint32_t v, float rgb[3]) {
    if (!f || !rgb) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (bad_texel(f, x, y) || l >= f->info.light_count || v >= f->info.view_count) return fail(BTFZ_ERROR_ARGUMENT, "index out of range");
    f->ev->rgb(x, y, l, v, rgb);
    return BTFZ_OK;
}

int btfz_eval_direction(const btfz_file* f, uint32_t x, uint32_t y, float lt, float lp, float vt, float vp, float rgb[3]) {
    if (!f || !rgb) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (bad_texel(f, x, y)) return fail(BTFZ_ERROR_ARGUMENT, "texel out of range");
    f->ev->rgb_at(x, y, btfz::Direction{lt, lp}, btfz::Direction{vt, vp}, rgb);
    return BTFZ_OK;
}

int btfz_eval_channel(const btfz_file* f, uint32_t channel, uint32_t x, uint32_t y, uint32_t l, uint32_t v, float* value) {
    if (!f || !value) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->m.channels.size() || bad_texel(f, x, y) || l >= f->info.light_count || v >= f->info.view_count)
        return fail(BTFZ_ERROR_ARGUMENT, "index out of range");
    *value = f->ev->value(channel, x, y, l, v);
    return BTFZ_OK;
}

int btfz_get_stream(const btfz_file* f, uint32_t channel, int stream, const void** data, uint64_t* bytes) {
    if (!f || !data || !bytes) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->streams.size() || stream < 0 || stream > BTFZ_STREAM_FIRST) return fail(BTFZ_ERROR_ARGUMENT, "channel or stream out of range");
    const auto& s = f->streams[channel][size_t(stream)];
    if (stream == BTFZ_STREAM_FIRST && s.empty()) return fail(BTFZ_ERROR_LIMITS, "more than 2^32 coefficients: no u32 first-coefficient stream");
    *data = s.data();
    *bytes = s.size();
    return BTFZ_OK;
}

int btfz_get_dictionary(const btfz_file* f, uint32_t channel, const uint16_t** data, uint64_t* count) {
    if (!f || !data || !count) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->dicts.size()) return fail(BTFZ_ERROR_ARGUMENT, "channel out of range");
    *data = f->dicts[channel].data();
    *count = f->dicts[channel].size();
    return BTFZ_OK;
}

int btfz_get_normalization(const btfz_file* f, const float** mean, const float** stddev, uint64_t* count) {
    if (!f || !mean || !stddev || !count) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    const bool n = f->m.pre.normalize;
    *mean = n ? f->m.pre.mean.data() : nullptr;
    *stddev = n ? f->m.pre.stddev.data() : nullptr;
    *count = n ? f->m.pre.mean.size() : 0;
    return BTFZ_OK;
}

int btfz_get_gpu_words(btfz_file* f, const uint32_t** words, uint64_t* count) {
    if (!f || !words || !count) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    try {
        if (f->gpu_words.empty()) f->gpu_words = btfz::pack_gpu_material(f->m);
    } catch (const std::bad_alloc&) {
        return fail(BTFZ_ERROR_MEMORY, "out of memory packing the GPU layout");
    } catch (const std::exception& e) {
        return fail(BTFZ_ERROR_ARGUMENT, e.what());
    }
    *words = f->gpu_words.data();
    *count = f->gpu_words.size();
    return BTFZ_OK;
}

}  // extern "C"
