/* btfz.h: plain C API of the .btfz reader (spec/btfz-v1.md). Safe for untrusted input: every
 * function validates the file as the spec requires and returns a distinct negative code for each
 * kind of failure. No function aborts, throws or prints.
 *
 * Memory: btfz_open_file/_memory/_callback decode the whole material (every tile) into memory
 * owned by the handle; every pointer a btfz_get_* function hands out stays valid until btfz_close
 * and must not be freed. btfz_open_*_streaming read the header, index and metadata only; tiles are
 * then loaded and dropped on demand (spec 6.5), and evaluating a texel of a tile that is not
 * loaded returns BTFZ_ERROR_NOT_RESIDENT. A whole handle holds about 23 bytes per coefficient
 * (the streams as stored, the decoded model, the evaluator's 12-byte terms), a loaded tile about 18.
 * Dictionaries: 6 bytes per element (decoded floats, the fp16 of btfz_get_dictionary); the joint
 * angular kind's (nL nV) x r bases 4 more (a float copy stored by pair, which the evaluator reads;
 * spec 6.9).
 * Threads: a handle may be used from several threads at once for the const (get/eval) functions;
 * btfz_load_tile, btfz_drop_tile, btfz_get_gpu_words and (on streaming handles) btfz_get_stream
 * must not run at the same time as any other call on the same handle.
 */
#ifndef BTFZ_H
#define BTFZ_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32) && defined(BTFZ_BUILD_SHARED)
#define BTFZ_API __declspec(dllexport)
#elif defined(_WIN32) && defined(BTFZ_USE_SHARED)
#define BTFZ_API __declspec(dllimport)
#elif defined(__GNUC__)
#define BTFZ_API __attribute__((visibility("default")))
#else
#define BTFZ_API
#endif

/* The container version this library reads and writes. */
#define BTFZ_FORMAT_VERSION_MAJOR 1
#define BTFZ_FORMAT_VERSION_MINOR 0
/* Version of this C API; grows when functions are added. */
#define BTFZ_C_API_VERSION 3
/* Version of the btfz release this header belongs to; the build reads the project version from
 * here (CMakeLists.txt). btfz_version() reports the library actually linked, at run time. */
#define BTFZ_VERSION_MAJOR 0
#define BTFZ_VERSION_MINOR 1
#define BTFZ_VERSION_PATCH 0
#define BTFZ_VERSION "0.1.0"

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes. Every function returns BTFZ_OK (0) or one of these. */
enum {
    BTFZ_OK = 0,
    BTFZ_ERROR_HEADER = -1,      /* not a .btfz file: identifier, kind or header checksum wrong */
    BTFZ_ERROR_VERSION = -2,     /* a major version this library does not read */
    BTFZ_ERROR_TRUNCATED = -3,   /* the data end before the file does */
    BTFZ_ERROR_CORRUPT = -4,     /* any other violation of the spec (details: btfz_error_message) */
    BTFZ_ERROR_LIMITS = -5,      /* a size or count exceeds the limits passed to open */
    BTFZ_ERROR_UNSUPPORTED = -6, /* an unknown critical chunk (written by a newer writer) */
    BTFZ_ERROR_ENSEMBLE = -7,    /* the external ensemble the material names was not found */
    BTFZ_ERROR_IO = -8,          /* the file cannot be opened or read, or the callback failed */
    BTFZ_ERROR_ARGUMENT = -9,    /* a null pointer or an index out of range was passed */
    BTFZ_ERROR_MEMORY = -10,     /* out of memory */
    BTFZ_ERROR_NOT_RESIDENT = -11 /* streaming: the texel's tile is not loaded (btfz_load_tile) */
};

typedef struct btfz_file btfz_file;

/* Limits enforced before anything is allocated (spec section 5.7). Pass NULL for the defaults:
 * 2^20 chunks, 2 GiB per chunk, 16 GiB of uncompressed chunks in all. */
typedef struct btfz_limits {
    uint64_t max_chunk_bytes;
    uint64_t max_total_bytes;
    uint32_t max_chunks;
} btfz_limits;

/* Reads `size` bytes at `offset` of the file into `dst`; returns the number of bytes read
 * (anything less than `size` is a failure, BTFZ_ERROR_IO). Called only with ranges inside the
 * file size given to btfz_open_callback. */
typedef uint64_t (*btfz_read_fn)(void* user, uint64_t offset, void* dst, uint64_t size);

/* Opens a material file. `path` is a NUL-terminated path; `out` receives the handle (set to NULL on
 * failure). A material that names an external ensemble is resolved from the file's folder. */
BTFZ_API int btfz_open_file(const char* path, const btfz_limits* limits, btfz_file** out);
/* Opens a material held in memory: `data` points to `size` bytes, needed only during the call.
 * A material with an external ensemble fails with BTFZ_ERROR_ENSEMBLE. */
BTFZ_API int btfz_open_memory(const void* data, size_t size, const btfz_limits* limits, btfz_file** out);
/* Opens a material through the engine's own I/O: `size` is the file size in bytes; `read` is
 * called (during this call only) with `user`. External ensembles: as btfz_open_memory. */
BTFZ_API int btfz_open_callback(btfz_read_fn read, void* user, uint64_t size, const btfz_limits* limits, btfz_file** out);
/* Frees the handle and everything it handed out. NULL is allowed. */
BTFZ_API void btfz_close(btfz_file* file);

/* A description of the last failure on the calling thread ("" when none): names the chunk, the byte
 * offset and what was expected. Valid until the next btfz call on this thread. */
BTFZ_API const char* btfz_error_message(void);
/* The name of a return code ("BTFZ_ERROR_TRUNCATED"); "unknown" for other values. */
BTFZ_API const char* btfz_result_name(int code);
/* The version of the linked library, "MAJOR.MINOR.PATCH" (BTFZ_VERSION of its build), and its C API
 * version (BTFZ_C_API_VERSION of its build): a program built against a newer header can check that
 * the functions it calls exist. */
BTFZ_API const char* btfz_version(void);
BTFZ_API int btfz_c_api_version(void);

/* Material layout. Flags: bit 0 log, bit 1 YUV, bit 2 per-angle normalisation (META preprocess),
 * bit 3 ratio chroma (v1.3 CHRM, spec 6.11: channels f(Y), U / (Y + e), V / (Y + e)). */
typedef struct btfz_info {
    uint32_t width, height;            /* texels */
    uint32_t m1, m2;                   /* patch size */
    uint32_t patches_x, patches_y;     /* ceil(width / m1), ceil(height / m2) */
    uint32_t tile_patches_x, tile_patches_y, tiles_x, tiles_y;
    uint32_t light_count, view_count;  /* nL, nV */
    uint32_t K;                        /* dictionaries per channel */
    uint32_t channel_count;            /* 1..3 */
    uint32_t preprocess_flags;
    float log_epsilon;
} btfz_info;
/* Fills *info. Preconditions: file and info not NULL. */
BTFZ_API int btfz_get_info(const btfz_file* file, btfz_info* info);
/* The dictionary kind of channel `channel` (< channel_count; spec 6.9, its META channel record;
 * C API version 3): *joint_rank receives 0 for separable 4D dictionaries (U1, U2, U3, U4 per
 * dictionary), r > 0 for the joint angular kind (U1, U2 and one (nL nV) x r basis J over the
 * light-view pairs). Channels of one file may differ (e.g. Y joint, U and V separable). The channel
 * argument came while version 3 was unreleased (it was introduced and changed the same day), so
 * the C API version stays 3. */
BTFZ_API int btfz_get_joint_rank(const btfz_file* file, uint32_t channel, uint32_t* joint_rank);

/* Direction `index` of the light table (`table` = 0, index < light_count) or the view table
 * (`table` = 1, index < view_count), in radians: theta from +z, phi = atan2(y, x). */
BTFZ_API int btfz_get_direction(const btfz_file* file, int table, uint32_t index, float* theta, float* phi);

typedef struct btfz_channel_info {
    char name;                   /* 'Y', 'U', 'V', 'R', 'G' or 'B' */
    uint32_t tau;
    float epsilon;
    uint64_t coefficient_count;  /* sum of the per-patch counts */
} btfz_channel_info;
/* Channel `channel` < channel_count. */
BTFZ_API int btfz_get_channel(const btfz_file* file, uint32_t channel, btfz_channel_info* info);

/* Linear RGB of texel (x < width, y < height) at sampled light l < light_count and view
 * v < view_count (spec 8.1, 8.2) into rgb[0..2]. Absent channels count as 0 in log space. */
BTFZ_API int btfz_eval_sampled(const btfz_file* file, uint32_t x, uint32_t y, uint32_t l, uint32_t v, float rgb[3]);
/* Linear RGB at arbitrary directions (radians, finite) by nearest-two interpolation (spec 8.3). */
BTFZ_API int btfz_eval_direction(const btfz_file* file, uint32_t x, uint32_t y, float light_theta, float light_phi,
                                 float view_theta, float view_phi, float rgb[3]);
/* One channel's normalised-space value (spec 8.1) at sampled directions into *value. */
BTFZ_API int btfz_eval_channel(const btfz_file* file, uint32_t channel, uint32_t x, uint32_t y, uint32_t l, uint32_t v,
                               float* value);

/* Raw streams for GPU upload, of all patches in patch order p = px + patches_x py (not tile order),
 * packed as in a v1.0 file (little-endian; spec 6.6), also when the file stores its locations and
 * values in the layered encoding of v1.1 (spec 6.8): absolute locations, by decreasing |value|: */
enum {
    BTFZ_STREAM_MEMBERSHIP = 0, /* u8 per patch                          : patches bytes */
    BTFZ_STREAM_COUNTS = 1,     /* u16 per patch                         : 2 patches bytes */
    BTFZ_STREAM_LOCATIONS = 2,  /* u24 per coefficient, spec 6.6         : 3 coefficient_count bytes */
    BTFZ_STREAM_VALUES = 3,     /* fp16 per coefficient                  : 2 coefficient_count bytes */
    BTFZ_STREAM_FIRST = 4       /* u32 per patch + 1: index of the patch's first coefficient (prefix sum of
                                   counts, not stored in the file)       : 4 (patches + 1) bytes */
};
/* *data receives the stream, *bytes its size in bytes. */
BTFZ_API int btfz_get_stream(const btfz_file* file, uint32_t channel, int stream, const void** data, uint64_t* bytes);
/* The channel's dictionaries as fp16 bit patterns in the layout of spec 6.3 (all mode-1 matrices,
 * then mode 2, 3, 4; column-major): *count receives K (m1^2 + m2^2 + nL^2 + nV^2). Joint angular
 * kind (btfz_get_joint_rank r > 0): the DICJ layout of spec 6.9, modes 1 and 2, then K matrices J of
 * (nL nV) x r, column-major: *count = K (m1^2 + m2^2 + nL nV r). */
BTFZ_API int btfz_get_dictionary(const btfz_file* file, uint32_t channel, const uint16_t** data, uint64_t* count);
/* Per-angle mean and standard deviation, j = l + nL v, *count = nL nV; both NULL and *count = 0 when
 * the material is not normalised. From NORM (f32) or, in a v1.4 file, NRMH (spec 6.12): there the f16
 * values, exactly, as floats. */
BTFZ_API int btfz_get_normalization(const btfz_file* file, const float** mean, const float** stddev, uint64_t* count);
/* The whole material as the 32-bit words that shaders/btfz_decode.glsl reads (layout:
 * btfz/gpu_layout.hpp): upload them into one storage buffer. *words stays valid until btfz_close;
 * *count receives the number of words. Built on first call. */
BTFZ_API int btfz_get_gpu_words(btfz_file* file, const uint32_t** words, uint64_t* count);

/* ---- Batches (CPU renderers) ----
 * Many queries in one call, on `threads` threads (0: one per hardware thread; small batches use
 * fewer). Each result is computed exactly as by the single call, so results do not depend on the
 * thread count. rgb receives 3 floats per query. Every query is checked before any is evaluated:
 * on failure the code names the first bad query (btfz_error_message) and rgb is unspecified. */
typedef struct btfz_sample_query {
    uint32_t x, y;        /* texel */
    uint32_t light, view; /* sampled direction indices */
} btfz_sample_query;
typedef struct btfz_direction_query {
    uint32_t x, y;
    float light_theta, light_phi, view_theta, view_phi; /* radians, as btfz_eval_direction */
} btfz_direction_query;
BTFZ_API int btfz_eval_sampled_batch(const btfz_file* file, const btfz_sample_query* queries, size_t count, float* rgb,
                                     uint32_t threads);
BTFZ_API int btfz_eval_direction_batch(const btfz_file* file, const btfz_direction_query* queries, size_t count,
                                       float* rgb, uint32_t threads);

/* ---- Streaming and progressive loading (spec 6.5 tiles, 6.6 coefficient order) ----
 * The btfz_open_*_streaming calls read the header, chunk index and metadata (with the dictionaries)
 * and no tile. The source must stay available until btfz_close: the file stays open (mapped), the
 * memory must outlive the handle, the callback is called from btfz_load_tile. External ensembles:
 * as the whole-material calls. btfz_get_info, _direction, _channel, _dictionary and
 * _normalization work at once; btfz_get_stream and btfz_get_gpu_words need every tile loaded (at
 * any prefix) and then describe the loaded coefficients; their pointers stay valid until the next
 * load, drop or close. */
BTFZ_API int btfz_open_file_streaming(const char* path, const btfz_limits* limits, btfz_file** out);
BTFZ_API int btfz_open_memory_streaming(const void* data, size_t size, const btfz_limits* limits, btfz_file** out);
BTFZ_API int btfz_open_callback_streaming(btfz_read_fn read, void* user, uint64_t size, const btfz_limits* limits,
                                          btfz_file** out);
/* Tiles: tile t = tx + tiles_x ty covers tile_patches_x x tile_patches_y patches (btfz_info). */
BTFZ_API int btfz_tile_count(const btfz_file* file, uint32_t* count);
BTFZ_API int btfz_tile_of_texel(const btfz_file* file, uint32_t x, uint32_t y, uint32_t* tile);
/* Reads, checks and decompresses tile `tile` of every channel, keeping at most max_coefficients
 * coefficients of each patch (BTFZ_ALL_COEFFICIENTS: all). Coefficients are stored by decreasing
 * magnitude, so a prefix is the best approximation with that many terms: the error falls as the
 * prefix grows. Loading a resident tile again replaces it (another prefix). Streaming handles only. */
#define BTFZ_ALL_COEFFICIENTS 0xFFFFFFFFu
BTFZ_API int btfz_load_tile(btfz_file* file, uint32_t tile, uint32_t max_coefficients);
/* Frees a tile's coefficients; its texels then return BTFZ_ERROR_NOT_RESIDENT. Streaming handles only. */
BTFZ_API int btfz_drop_tile(btfz_file* file, uint32_t tile);
/* *resident = 1 when the tile is loaded (always, for a whole-material handle); *max_coefficients
 * (may be NULL) receives the prefix it was loaded with (BTFZ_ALL_COEFFICIENTS for whole handles). */
BTFZ_API int btfz_get_residency(const btfz_file* file, uint32_t tile, int* resident, uint32_t* max_coefficients);
/* Coefficient data held, counted as the file stores it (spec 6.7): per patch and channel 1 byte of
 * membership and 2 of count, per kept coefficient 3 bytes of location and 2 of value. */
BTFZ_API int btfz_resident_bytes(const btfz_file* file, uint64_t* bytes);

#ifdef __cplusplus
}
#endif

#endif /* BTFZ_H */
