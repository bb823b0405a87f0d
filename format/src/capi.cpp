// The C API of btfz.h over the C++ reader and evaluator; no exception crosses it.
#include "btfz/btfz.h"
#include "btfz/gpu_layout.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <thread>
#include <new>
#include <string>

#include "btfz/evaluate.hpp"
#include "btfz/half.hpp"
#include "btfz/reader.hpp"
#include "bytes.hpp"
#include "decoder.hpp"

namespace {
// One channel of a resident tile (streaming handles): the tile's patches in tile order, each with
// at most the prefix of coefficients the load asked for.
struct TileChannel {
    std::vector<uint8_t> membership;
    std::vector<uint32_t> first;  // tile-local patch i: coefficients [first[i], first[i + 1])
    std::vector<uint32_t> locations;
    std::vector<uint16_t> values;
    std::vector<btfz::Term> terms;  // the same coefficients decoded for the evaluator (when they fit)
};
struct TileSlot {
    bool resident = false;
    uint32_t prefix = 0;  // the max_coefficients of the load
    uint64_t bytes = 0;   // stored-format bytes held (spec 6.7 terms: 1 + 2 per patch, 3 + 2 per coefficient)
    std::vector<TileChannel> ch;
};
}  // namespace

struct btfz_file {
    // Whole handles: the complete material. Streaming handles: metadata, normalisation and
    // dictionaries only (coefficient streams empty); the coefficients live in `tiles`.
    btfz::Material m;
    std::unique_ptr<btfz::Evaluator> ev;
    btfz_info info{};
    // Per channel: membership, counts, locations, values, first (btfz.h stream order).
    std::vector<std::array<std::vector<uint8_t>, 5>> streams;
    std::vector<std::vector<uint16_t>> dicts;
    std::vector<uint32_t> gpu_words;  // pack_gpu_material, built on first request
    // Tile of each patch and the patch's index inside its tile (both kinds of handle).
    std::vector<uint32_t> patch_tile, patch_local;
    // Streaming only.
    std::unique_ptr<btfz::Reader> reader;
    std::vector<TileSlot> tiles;
    btfz::Material assembled;  // every tile at its loaded prefix, patch order (streams, GPU words)
    bool assembled_valid = false;
    bool streaming() const { return reader != nullptr; }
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
    } catch (const btfz::NotResident& e) {
        return fail(BTFZ_ERROR_NOT_RESIDENT, e.what());
    } catch (const std::out_of_range& e) {
        return fail(BTFZ_ERROR_ARGUMENT, e.what());
    } catch (const std::exception& e) {
        return fail(BTFZ_ERROR_CORRUPT, e.what());
    }
}

// Membership, counts, locations, values and first-coefficient streams of a material in patch order.
void build_streams(btfz_file& f, const btfz::Material& m) {
    f.streams.clear();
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
        f.streams.push_back(std::move(s));
    }
}

// Everything but the coefficients: info, dictionaries, the patch -> tile map.
void describe(btfz_file& f, const btfz::Reader& r) {
    const btfz::Material& m = f.m;
    f.info = btfz_info{m.width, m.height, m.m1, m.m2, m.patches_x(), m.patches_y(), r.tile_patches_x(), r.tile_patches_y(),
                       r.tiles_x(), r.tiles_y(), uint32_t(m.lights.size()), uint32_t(m.views.size()), m.K,
                       uint32_t(m.channels.size()),
                       (m.pre.log ? 1u : 0u) | (m.pre.yuv ? 2u : 0u) | (m.pre.normalize ? 4u : 0u) |
                           (m.pre.ratio_chroma ? 8u : 0u),
                       m.pre.log_epsilon};
    for (const auto& ch : m.channels) {
        std::vector<uint16_t> d;
        for (int j = 0; j < 4; ++j)
            for (float x : ch.ensemble.mode[j]) d.push_back(btfz::float_to_half(x));  // exact: the values came from fp16
        f.dicts.push_back(std::move(d));
    }
    f.patch_tile.assign(m.patch_count(), 0);
    f.patch_local.assign(m.patch_count(), 0);
    for (uint32_t t = 0; t < r.tile_count(); ++t) {
        const std::vector<uint32_t> ps = r.tile_patches(t);
        for (uint32_t i = 0; i < ps.size(); ++i) {
            f.patch_tile[ps[i]] = t;
            f.patch_local[ps[i]] = i;
        }
    }
}

int finish_open(std::unique_ptr<btfz::Reader> r, btfz_file** out) {
    if (!r->is_material()) return fail(BTFZ_ERROR_CORRUPT, "an ensemble file, expected a material");
    auto f = std::make_unique<btfz_file>();
    f->m = r->read_all();
    describe(*f, *r);
    build_streams(*f, f->m);
    f->ev = std::make_unique<btfz::Evaluator>(f->m);
    *out = f.release();
    return BTFZ_OK;
}

// Streaming: keeps the reader (and through it the source) for later tile loads.
int finish_open_streaming(std::unique_ptr<btfz::Reader> r, bool ensemble_ok, btfz_file** out) {
    if (!r->is_material()) return fail(BTFZ_ERROR_CORRUPT, "an ensemble file, expected a material");
    if (r->has_external_ensemble() && !ensemble_ok)
        return fail(BTFZ_ERROR_ENSEMBLE, "the material names an external ensemble (" + r->external_ensemble_name() +
                                             ") that was not found");
    auto f = std::make_unique<btfz_file>();
    f->m = r->material();
    describe(*f, *r);
    f->tiles.resize(r->tile_count());
    btfz_file* raw = f.get();
    f->ev = std::make_unique<btfz::Evaluator>(f->m, [raw](size_t c, uint32_t p, btfz::PatchView& pv) {
        const TileSlot& t = raw->tiles[raw->patch_tile[p]];
        if (!t.resident) return false;
        const TileChannel& tc = t.ch[c];
        const uint32_t i = raw->patch_local[p];
        pv.k = tc.membership[i];
        pv.count = tc.first[i + 1] - tc.first[i];
        pv.locations = tc.locations.data() + tc.first[i];
        pv.values = tc.values.data() + tc.first[i];
        pv.terms = tc.terms.empty() ? nullptr : tc.terms.data() + tc.first[i];
        return true;
    });
    f->reader = std::move(r);
    *out = f.release();
    return BTFZ_OK;
}

// Resolves a file's external ensemble from its folder (same rule as btfz::read_material: the ENSR
// name first, then the folder); true when found or not needed.
bool attach_from_folder(btfz::Reader& r, const char* path, const btfz_limits* limits) {
    if (!r.has_external_ensemble()) return true;
    for (const auto& c : btfz::ensemble_candidates(btfz::folder_of(path), r.external_ensemble_name())) {
        try {
            auto e = btfz::Reader::open_file(c, limits_of(limits));
            if (e->is_ensemble() && e->ensemble_hash() == r.external_ensemble_hash()) {
                r.attach_ensemble(e->ensemble(), e->ensemble_hash());
                return true;
            }
        } catch (const btfz::FormatError&) {
        } catch (const btfz::IoError&) {
        }
    }
    return false;
}

bool bad_texel(const btfz_file* f, uint32_t x, uint32_t y) { return x >= f->info.width || y >= f->info.height; }

bool finite4(float a, float b, float c, float d) { return std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(d); }

// A streaming handle's texel whose tile is not loaded (x, y already checked).
bool absent(const btfz_file* f, uint32_t x, uint32_t y) {
    return f->streaming() && !f->tiles[f->patch_tile[f->ev->patch_of(x, y)]].resident;
}
int fail_absent(const btfz_file* f, uint32_t x, uint32_t y) {
    return fail(BTFZ_ERROR_NOT_RESIDENT, "texel (" + std::to_string(x) + ", " + std::to_string(y) + ") lies in tile " +
                                             std::to_string(f->patch_tile[f->ev->patch_of(x, y)]) + ", which is not loaded");
}

// Streams and GPU words of a streaming handle: every tile must be resident (at any prefix); the
// material is assembled in patch order once per change of residency.
int ensure_assembled(btfz_file* f) {
    if (!f->streaming() || f->assembled_valid) return BTFZ_OK;
    for (uint32_t t = 0; t < f->tiles.size(); ++t)
        if (!f->tiles[t].resident)
            return fail(BTFZ_ERROR_NOT_RESIDENT, "tile " + std::to_string(t) + " is not loaded: whole-material streams need every tile");
    btfz::Material a = f->m;
    const uint32_t P = a.patch_count();
    for (size_t c = 0; c < a.channels.size(); ++c) {
        btfz::SparseChannel& ch = a.channels[c];
        ch.membership.assign(P, 0);
        ch.counts.assign(P, 0);
        ch.locations.clear();
        ch.values.clear();
        for (uint32_t p = 0; p < P; ++p) {
            const TileChannel& tc = f->tiles[f->patch_tile[p]].ch[c];
            const uint32_t i = f->patch_local[p];
            ch.membership[p] = tc.membership[i];
            ch.counts[p] = uint16_t(tc.first[i + 1] - tc.first[i]);
            ch.locations.insert(ch.locations.end(), tc.locations.begin() + tc.first[i], tc.locations.begin() + tc.first[i + 1]);
            ch.values.insert(ch.values.end(), tc.values.begin() + tc.first[i], tc.values.begin() + tc.first[i + 1]);
        }
    }
    f->assembled = std::move(a);
    build_streams(*f, f->assembled);
    f->gpu_words.clear();
    f->assembled_valid = true;
    return BTFZ_OK;
}

void invalidate(btfz_file* f) {
    f->assembled_valid = false;
    f->assembled = btfz::Material{};
    f->streams.clear();
    f->gpu_words.clear();
}

unsigned thread_count(uint32_t asked, size_t n) {
    unsigned t = asked ? asked : std::max(1u, std::thread::hardware_concurrency());
    // At least 64 queries per thread: below that a thread costs more than it saves.
    const size_t most = std::max<size_t>(1, n / 64);
    return unsigned(std::min<size_t>(t, most));
}

// Runs body(i) for i in [0, n) on `threads` threads, contiguous ranges each. body cannot fail.
template <class F>
int parallel_for(size_t n, unsigned threads, F body) {
    if (threads <= 1) {
        for (size_t i = 0; i < n; ++i) body(i);
        return BTFZ_OK;
    }
    std::vector<std::thread> pool;
    try {
        pool.reserve(threads - 1);
        for (unsigned t = 1; t < threads; ++t)
            pool.emplace_back([=] {
                for (size_t i = n * t / threads; i < n * (t + 1) / threads; ++i) body(i);
            });
    } catch (const std::exception&) {
        for (auto& th : pool) th.join();
        return fail(BTFZ_ERROR_MEMORY, "cannot start evaluation threads");
    }
    for (size_t i = 0; i < n / threads; ++i) body(i);
    for (auto& th : pool) th.join();
    return BTFZ_OK;
}
}  // namespace

extern "C" {

int btfz_open_file(const char* path, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!path) return fail(BTFZ_ERROR_ARGUMENT, "path is NULL");
    return guarded([&] {
        auto r = btfz::Reader::open_file(path, limits_of(limits));
        attach_from_folder(*r, path, limits);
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
        case BTFZ_ERROR_NOT_RESIDENT: return "BTFZ_ERROR_NOT_RESIDENT";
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

int btfz_get_joint_rank(const btfz_file* f, uint32_t channel, uint32_t* joint_rank) {
    if (!f || !joint_rank) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->m.channels.size()) return fail(BTFZ_ERROR_ARGUMENT, "channel out of range");
    // Per channel (the META channel record's joint_rank, spec 6.9).
    *joint_rank = f->m.channels[channel].ensemble.joint_rank;
    return BTFZ_OK;
}

int btfz_eval_sampled(const btfz_file* f, uint32_t x, uint32_t y, uint32_t l, uint32_t v, float rgb[3]) {
    if (!f || !rgb) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (bad_texel(f, x, y) || l >= f->info.light_count || v >= f->info.view_count) return fail(BTFZ_ERROR_ARGUMENT, "index out of range");
    if (absent(f, x, y)) return fail_absent(f, x, y);
    f->ev->rgb(x, y, l, v, rgb);
    return BTFZ_OK;
}

int btfz_eval_direction(const btfz_file* f, uint32_t x, uint32_t y, float lt, float lp, float vt, float vp, float rgb[3]) {
    if (!f || !rgb) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (bad_texel(f, x, y)) return fail(BTFZ_ERROR_ARGUMENT, "texel out of range");
    if (!finite4(lt, lp, vt, vp)) return fail(BTFZ_ERROR_ARGUMENT, "direction angles must be finite");
    if (absent(f, x, y)) return fail_absent(f, x, y);
    f->ev->rgb_at(x, y, btfz::Direction{lt, lp}, btfz::Direction{vt, vp}, rgb);
    return BTFZ_OK;
}

int btfz_eval_channel(const btfz_file* f, uint32_t channel, uint32_t x, uint32_t y, uint32_t l, uint32_t v, float* value) {
    if (!f || !value) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->m.channels.size() || bad_texel(f, x, y) || l >= f->info.light_count || v >= f->info.view_count)
        return fail(BTFZ_ERROR_ARGUMENT, "index out of range");
    if (absent(f, x, y)) return fail_absent(f, x, y);
    *value = f->ev->value(channel, x, y, l, v);
    return BTFZ_OK;
}

int btfz_get_stream(const btfz_file* f, uint32_t channel, int stream, const void** data, uint64_t* bytes) {
    if (!f || !data || !bytes) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (channel >= f->m.channels.size() || stream < 0 || stream > BTFZ_STREAM_FIRST) return fail(BTFZ_ERROR_ARGUMENT, "channel or stream out of range");
    if (f->streaming()) {
        // Built from the tiles on first request after a load or drop (btfz.h: not concurrent with them).
        const int r = guarded([&] { return ensure_assembled(const_cast<btfz_file*>(f)); });
        if (r != BTFZ_OK) return r;
    }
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
    if (f->streaming()) {
        const int r = guarded([&] { return ensure_assembled(f); });
        if (r != BTFZ_OK) return r;
    }
    try {
        if (f->gpu_words.empty()) f->gpu_words = btfz::pack_gpu_material(f->streaming() ? f->assembled : f->m);
    } catch (const std::bad_alloc&) {
        return fail(BTFZ_ERROR_MEMORY, "out of memory packing the GPU layout");
    } catch (const std::exception& e) {
        return fail(BTFZ_ERROR_ARGUMENT, e.what());
    }
    *words = f->gpu_words.data();
    *count = f->gpu_words.size();
    return BTFZ_OK;
}

int btfz_open_file_streaming(const char* path, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!path) return fail(BTFZ_ERROR_ARGUMENT, "path is NULL");
    return guarded([&] {
        auto r = btfz::Reader::open_file(path, limits_of(limits));
        const bool ok = attach_from_folder(*r, path, limits);
        return finish_open_streaming(std::move(r), ok, out);
    });
}

int btfz_open_memory_streaming(const void* data, size_t size, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!data) return fail(BTFZ_ERROR_ARGUMENT, "data is NULL");
    return guarded([&] {
        return finish_open_streaming(btfz::Reader::open_memory(static_cast<const uint8_t*>(data), size, limits_of(limits)), false, out);
    });
}

int btfz_open_callback_streaming(btfz_read_fn read, void* user, uint64_t size, const btfz_limits* limits, btfz_file** out) {
    if (!out) return fail(BTFZ_ERROR_ARGUMENT, "out is NULL");
    *out = nullptr;
    if (!read) return fail(BTFZ_ERROR_ARGUMENT, "read is NULL");
    return guarded([&] {
        auto cb = [read, user](uint64_t off, void* dst, size_t n) { return size_t(read(user, off, dst, n)); };
        return finish_open_streaming(btfz::Reader::open_callback(cb, size, limits_of(limits)), false, out);
    });
}

int btfz_tile_count(const btfz_file* f, uint32_t* count) {
    if (!f || !count) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    *count = f->info.tiles_x * f->info.tiles_y;
    return BTFZ_OK;
}

int btfz_tile_of_texel(const btfz_file* f, uint32_t x, uint32_t y, uint32_t* tile) {
    if (!f || !tile) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (bad_texel(f, x, y)) return fail(BTFZ_ERROR_ARGUMENT, "texel out of range");
    *tile = f->patch_tile[f->ev->patch_of(x, y)];
    return BTFZ_OK;
}

int btfz_load_tile(btfz_file* f, uint32_t tile, uint32_t max_coefficients) {
    if (!f) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (!f->streaming()) return fail(BTFZ_ERROR_ARGUMENT, "the handle holds the whole material: open it with btfz_open_*_streaming to load tiles");
    if (tile >= f->tiles.size()) return fail(BTFZ_ERROR_ARGUMENT, "tile " + std::to_string(tile) + " out of range (" + std::to_string(f->tiles.size()) + " tiles)");
    return guarded([&] {
        TileSlot slot;
        slot.resident = true;
        slot.prefix = max_coefficients;
        for (size_t c = 0; c < f->m.channels.size(); ++c) {
            btfz::TileData d = f->reader->read_tile(c, tile);  // checksums and every check of the spec
            TileChannel tc;
            tc.membership = std::move(d.membership);
            tc.first.assign(d.counts.size() + 1, 0);
            uint64_t q = 0;
            for (size_t i = 0; i < d.counts.size(); ++i) {
                // Coefficients are stored by decreasing |value| (spec 6.6): a prefix is the best n-term subset.
                const uint32_t keep = std::min<uint32_t>(d.counts[i], max_coefficients);
                tc.locations.insert(tc.locations.end(), d.locations.begin() + q, d.locations.begin() + q + keep);
                tc.values.insert(tc.values.end(), d.values.begin() + q, d.values.begin() + q + keep);
                q += d.counts[i];
                tc.first[i + 1] = uint32_t(tc.locations.size());
            }
            const uint32_t rank = f->m.channels[c].ensemble.joint_rank;
            if (btfz::terms_fit(f->m.shape(), rank) && !tc.locations.empty()) {
                tc.terms.resize(tc.locations.size());
                btfz::decode_terms(f->m.shape(), tc.locations.data(), tc.values.data(), tc.terms.size(), tc.terms.data(),
                                   rank);
            }
            slot.bytes += 3 * uint64_t(tc.membership.size()) + 5 * uint64_t(tc.locations.size());
            slot.ch.push_back(std::move(tc));
        }
        f->tiles[tile] = std::move(slot);
        invalidate(f);
        return BTFZ_OK;
    });
}

int btfz_drop_tile(btfz_file* f, uint32_t tile) {
    if (!f) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (!f->streaming()) return fail(BTFZ_ERROR_ARGUMENT, "the handle holds the whole material: open it with btfz_open_*_streaming to drop tiles");
    if (tile >= f->tiles.size()) return fail(BTFZ_ERROR_ARGUMENT, "tile " + std::to_string(tile) + " out of range (" + std::to_string(f->tiles.size()) + " tiles)");
    f->tiles[tile] = TileSlot{};
    invalidate(f);
    return BTFZ_OK;
}

int btfz_get_residency(const btfz_file* f, uint32_t tile, int* resident, uint32_t* max_coefficients) {
    if (!f || !resident) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    if (tile >= f->info.tiles_x * f->info.tiles_y) return fail(BTFZ_ERROR_ARGUMENT, "tile out of range");
    const bool in = !f->streaming() || f->tiles[tile].resident;
    *resident = in ? 1 : 0;
    if (max_coefficients) *max_coefficients = !f->streaming() ? BTFZ_ALL_COEFFICIENTS : in ? f->tiles[tile].prefix : 0;
    return BTFZ_OK;
}

int btfz_resident_bytes(const btfz_file* f, uint64_t* bytes) {
    if (!f || !bytes) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    uint64_t b = 0;
    if (f->streaming()) {
        for (const TileSlot& t : f->tiles) b += t.bytes;
    } else {
        for (const auto& ch : f->m.channels) b += 3 * uint64_t(ch.membership.size()) + 5 * uint64_t(ch.locations.size());
    }
    *bytes = b;
    return BTFZ_OK;
}

int btfz_eval_sampled_batch(const btfz_file* f, const btfz_sample_query* q, size_t count, float* rgb, uint32_t threads) {
    if (!f || (count && (!q || !rgb))) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    // Every query is checked before any is evaluated, so the evaluation itself cannot fail.
    for (size_t i = 0; i < count; ++i) {
        if (bad_texel(f, q[i].x, q[i].y) || q[i].light >= f->info.light_count || q[i].view >= f->info.view_count)
            return fail(BTFZ_ERROR_ARGUMENT, "query " + std::to_string(i) + ": index out of range");
        if (absent(f, q[i].x, q[i].y)) {
            fail_absent(f, q[i].x, q[i].y);
            return fail(BTFZ_ERROR_NOT_RESIDENT, "query " + std::to_string(i) + ": " + g_error);
        }
    }
    const btfz::Evaluator* ev = f->ev.get();
    return parallel_for(count, thread_count(threads, count), [=](size_t i) { ev->rgb(q[i].x, q[i].y, q[i].light, q[i].view, rgb + 3 * i); });
}

int btfz_eval_direction_batch(const btfz_file* f, const btfz_direction_query* q, size_t count, float* rgb, uint32_t threads) {
    if (!f || (count && (!q || !rgb))) return fail(BTFZ_ERROR_ARGUMENT, "NULL argument");
    for (size_t i = 0; i < count; ++i) {
        if (bad_texel(f, q[i].x, q[i].y)) return fail(BTFZ_ERROR_ARGUMENT, "query " + std::to_string(i) + ": texel out of range");
        if (!finite4(q[i].light_theta, q[i].light_phi, q[i].view_theta, q[i].view_phi))
            return fail(BTFZ_ERROR_ARGUMENT, "query " + std::to_string(i) + ": direction angles must be finite");
        if (absent(f, q[i].x, q[i].y)) {
            fail_absent(f, q[i].x, q[i].y);
            return fail(BTFZ_ERROR_NOT_RESIDENT, "query " + std::to_string(i) + ": " + g_error);
        }
    }
    const btfz::Evaluator* ev = f->ev.get();
    return parallel_for(count, thread_count(threads, count), [=](size_t i) {
        ev->rgb_at(q[i].x, q[i].y, btfz::Direction{q[i].light_theta, q[i].light_phi}, btfz::Direction{q[i].view_theta, q[i].view_phi},
                   rgb + 3 * i);
    });
}

}  // extern "C"
