// Bonn DFMF .btf reader (btflib semantics). The layout is parsed and checked
// against the exact file length first; U factors are loaded, SxV is read per region. Regions are
// reconstructed per channel as one float matrix product through OpenBLAS (cblas_sgemm).
#include "btfz/io/bonn_btf.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <cblas.h>

#include "btfz/colour.hpp"
#include "btfz/half.hpp"
#include "btfz/io/directions.hpp"

namespace btfz::io {
namespace {

// Sequential reader over the file that knows the file length, so every field is bounds-checked
// before it is read and errors name the byte offset.
class FileCursor {
public:
    FileCursor(std::ifstream& f, const std::string& path, uint64_t size) : f_(f), path_(path), size_(size) {}
    uint64_t offset() const { return pos_; }
    [[noreturn]] void fail(const std::string& what) const {
        throw std::runtime_error(path_ + ": " + what + " (at byte " + std::to_string(pos_) + ")");
    }
    void need(uint64_t n, const std::string& what) const {
        if (n > size_ - pos_)
            fail("truncated: " + what + " needs " + std::to_string(n) + " bytes, " + std::to_string(size_ - pos_) +
                 " left");
    }
    void read(void* dst, uint64_t n, const std::string& what) {
        need(n, what);
        if (!f_.read(static_cast<char*>(dst), std::streamsize(n))) fail("read error in " + what);
        pos_ += n;
    }
    template <class T>
    T get(const std::string& what) {
        T v;
        read(&v, sizeof v, what);
        return v;
    }
    void skip_back(uint64_t n) {
        pos_ -= n;
        f_.seekg(std::streamoff(pos_));
    }
    void skip(uint64_t n, const std::string& what) {
        need(n, what);
        pos_ += n;
        f_.seekg(std::streamoff(pos_));
    }

private:
    std::ifstream& f_;
    const std::string& path_;
    uint64_t size_, pos_ = 0;
};

float scalar_at(const uint8_t* p, uint8_t size) {
    switch (size) {
        case 2: { uint16_t h; std::memcpy(&h, p, 2); return half_to_float(h); }
        case 4: { float f; std::memcpy(&f, p, 4); return f; }
        default: { double d; std::memcpy(&d, p, 8); return float(d); }
    }
}

Direction read_direction(FileCursor& cur, const std::string& what) {
    Direction d;
    d.theta = cur.get<float>(what + " theta");
    d.phi = cur.get<float>(what + " phi");
    return d;
}

// OpenBLAS's thread count is process-wide; the engine's native backend sets it to 1 and runs its own
// tasks in parallel. The reader sets it for its products and puts the previous value back.
class BlasThreads {
public:
    explicit BlasThreads(int n) : saved_(openblas_get_num_threads()) {
        if (n != saved_) openblas_set_num_threads(n);
    }
    ~BlasThreads() {
        if (openblas_get_num_threads() != saved_) openblas_set_num_threads(saved_);
    }
    BlasThreads(const BlasThreads&) = delete;
    BlasThreads& operator=(const BlasThreads&) = delete;

private:
    int saved_;
};

// f(begin, end) over [0, n) in `threads` contiguous chunks; the first exception is rethrown.
template <class F>
void parallel_chunks(uint64_t n, uint32_t threads, F&& f) {
    const uint64_t T = std::max<uint64_t>(1, std::min<uint64_t>(threads, n));
    if (T == 1) {
        f(uint64_t(0), n);
        return;
    }
    std::exception_ptr error;
    std::mutex m;
    auto run = [&](uint64_t i) {
        try {
            f(n * i / T, n * (i + 1) / T);
        } catch (...) {
            std::lock_guard<std::mutex> lock(m);
            if (!error) error = std::current_exception();
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(T - 1);
    for (uint64_t i = 1; i < T; ++i) pool.emplace_back(run, i);
    run(0);
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}
}  // namespace

uint32_t dfmf_threads() {
    if (const char* env = std::getenv("BTFZ_THREADS")) {
        char* end = nullptr;
        const long v = std::strtol(env, &end, 10);
        if (end != env && *end == '\0' && v >= 1 && v <= 256) return uint32_t(v);
    }
    return std::max(1u, std::thread::hardware_concurrency());
}

double dfmf_sgemm_gflops(uint32_t M, uint32_t N, uint32_t K, uint32_t threads, double min_seconds) {
    if (M == 0 || N == 0 || K == 0) throw std::runtime_error("dfmf_sgemm_gflops: empty shape");
    if (threads == 0) threads = dfmf_threads();
    const BlasThreads bt{int(threads)};
    std::vector<float> A(size_t(M) * K), B(size_t(N) * K), C(size_t(M) * N);
    for (size_t i = 0; i < A.size(); ++i) A[i] = float((i * 7919) % 1000) / 1000.f - 0.5f;
    for (size_t i = 0; i < B.size(); ++i) B[i] = float((i * 104729) % 997) / 997.f - 0.5f;
    auto run = [&] {
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(M), int(N), int(K), 1.f, A.data(), int(K), B.data(),
                    int(K), 0.f, C.data(), int(N));
    };
    run();  // warm-up: thread start, packing buffers
    for (int probe = 0; probe < 4; ++probe) {
        const size_t r = (size_t(probe) * 131) % M, c = (size_t(probe) * 257 + 3) % N;
        double ref = 0, mag = 0;
        for (size_t q = 0; q < K; ++q) {
            ref += double(A[r * K + q]) * B[c * K + q];
            mag += std::fabs(double(A[r * K + q]) * B[c * K + q]);
        }
        if (std::fabs(ref - C[r * N + c]) > 1e-5 * mag + 1e-6)
            throw std::runtime_error("dfmf_sgemm_gflops: BLAS sgemm check failed");
    }
    double best = 0, total = 0;
    int reps = 0;
    while (reps < 3 || total < min_seconds) {
        const auto t0 = std::chrono::steady_clock::now();
        run();
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        total += sec;
        ++reps;
        best = std::max(best, 2.0 * M * double(N) * K / sec / 1e9);
    }
    return best;
}

BonnBtfSource::BonnBtfSource(const std::string& path, const DfmfOptions& opt) : path_(path), opt_(opt) {
    if (opt_.threads == 0) opt_.threads = dfmf_threads();
    if (opt_.threads > 256) throw std::runtime_error(path + ": DFMF reader threads " + std::to_string(opt_.threads) + " is not 1..256");
    file_.open(path, std::ios::binary);
    if (!file_) throw std::runtime_error(path + ": cannot open file");
    file_.seekg(0, std::ios::end);
    const uint64_t size = uint64_t(file_.tellg());
    file_.seekg(0);
    FileCursor cur(file_, path_, size);

    char sig[10] = {0};
    cur.read(sig, 9, "signature");
    if (std::memcmp(sig, "!DFMF08FC", 9) != 0)
        cur.fail("not a DFMF .btf file: signature is not '!DFMF08FC'");
    // btflib writes '!DFMF08FCR'; the form without 'R' (accepted by btf.hh) has no rotation block.
    char r = 0;
    cur.read(&r, 1, "signature");
    h_.rotations_flag = r == 'R';
    if (!h_.rotations_flag) cur.skip_back(1);

    // Meta block.
    const uint64_t meta_start = cur.offset();
    const uint32_t meta_size = cur.get<uint32_t>("meta block size");
    h_.version = cur.get<uint32_t>("meta block version");
    if (h_.version < 1 || h_.version > 4) cur.fail("meta block version " + std::to_string(h_.version) + " is not 1..4");
    cur.skip(3 * 80, "meta block strings");
    cur.skip(4 + 12, "meta block ppmm and rgb scale");
    if (h_.version > 1) h_.cosine_flag = cur.get<uint32_t>("cosine flag");
    if (h_.version > 2) {
        const uint32_t n = cur.get<uint32_t>("xml length");
        cur.skip(n, "xml text");
    }
    if (h_.version > 3) {
        const uint32_t n = cur.get<uint32_t>("channel count");
        if (n == 0 || n > 64) cur.fail("channel count " + std::to_string(n) + " is not 1..64");
        for (uint32_t i = 0; i < n; ++i) {
            const uint32_t len = cur.get<uint32_t>("channel name length");
            if (len > 256) cur.fail("channel name length " + std::to_string(len) + " is implausible");
            std::string name(len, '\0');
            cur.read(name.data(), len, "channel name");
            h_.channel_names.push_back(name.c_str());
        }
    } else {
        h_.channel_names = {"R", "G", "B"};
    }
    if (cur.offset() - meta_start != meta_size)
        throw std::runtime_error(path_ + ": meta block size field says " + std::to_string(meta_size) +
                                 " bytes but its fields take " + std::to_string(cur.offset() - meta_start) +
                                 " (at byte " + std::to_string(meta_start) + ")");

    // Sampling: only the first view's light list is used, the others are skipped.
    const uint32_t nV = cur.get<uint32_t>("view count");
    if (nV == 0 || nV > 100000) cur.fail("view count " + std::to_string(nV) + " is not 1..100000");
    for (uint32_t v = 0; v < nV; ++v) {
        h_.views.push_back(read_direction(cur, "view " + std::to_string(v)));
        const uint32_t nL = cur.get<uint32_t>("light count of view " + std::to_string(v));
        if (nL == 0 || nL > 100000) cur.fail("light count " + std::to_string(nL) + " of view " + std::to_string(v) + " is not 1..100000");
        if (v == 0) {
            for (uint32_t l = 0; l < nL; ++l) h_.lights.push_back(read_direction(cur, "light " + std::to_string(l)));
        } else {
            cur.skip(uint64_t(nL) * 8, "light directions of view " + std::to_string(v));
        }
    }
    validate_directions(h_.lights, path_ + ": light directions");
    validate_directions(h_.views, path_ + ": view directions");

    h_.width = cur.get<uint32_t>("width");
    h_.height = cur.get<uint32_t>("height");
    if (h_.width == 0 || h_.height == 0 || uint64_t(h_.width) * h_.height > (1ull << 32))
        cur.fail("image size " + std::to_string(h_.width) + " x " + std::to_string(h_.height) + " is invalid");
    if (h_.rotations_flag) {
        const uint32_t n = cur.get<uint32_t>("rotation count");
        cur.skip(uint64_t(n) * 9 * 4, "rotations");
    }
    cur.get<uint32_t>("component count");
    h_.colour_model = cur.get<int32_t>("colour model");
    for (float& m : h_.colour_mean) m = cur.get<float>("colour mean");
    for (float& m : h_.colour_matrix) m = cur.get<float>("colour matrix");
    static const int32_t known[] = {0, 1, 3, 4, 9, 10, 11, 12};
    if (std::find(std::begin(known), std::end(known), h_.colour_model) == std::end(known))
        cur.fail("colour model " + std::to_string(h_.colour_model) + " is not supported (0, 1, 3, 4, 9, 10, 11, 12)");
    if (h_.channel_names.size() != 3)
        throw std::runtime_error(path_ + ": " + std::to_string(h_.channel_names.size()) +
                                 " channels; only 3-channel colour files are supported");

    const uint64_t rows = uint64_t(h_.lights.size()) * h_.views.size(), cols = uint64_t(h_.width) * h_.height;
    for (size_t c = 0; c < h_.channel_names.size(); ++c) {
        const std::string ch = "channel " + std::to_string(c);
        DfmfHeader::Channel info;
        info.scalar_size = cur.get<uint8_t>(ch + " scalar size");
        if (info.scalar_size != 2 && info.scalar_size != 4 && info.scalar_size != 8)
            cur.fail(ch + ": scalar size " + std::to_string(info.scalar_size) + " is not 2, 4 or 8");
        info.k = cur.get<uint32_t>(ch + " component count");
        info.rows = cur.get<uint32_t>(ch + " rows");
        info.cols = cur.get<uint32_t>(ch + " cols");
        if (info.k == 0 || info.k > 4096) cur.fail(ch + ": component count " + std::to_string(info.k) + " is not 1..4096");
        if (info.rows != rows)
            cur.fail(ch + ": rows " + std::to_string(info.rows) + " != lights x views = " + std::to_string(rows));
        if (info.cols != cols)
            cur.fail(ch + ": cols " + std::to_string(info.cols) + " != width x height = " + std::to_string(cols));
        cur.skip(uint64_t(info.k) * info.scalar_size, ch + " S");
        info.u_offset = cur.offset();
        cur.skip(rows * info.k * info.scalar_size, ch + " U");
        info.sxv_offset = cur.offset();
        cur.skip(cols * info.k * info.scalar_size, ch + " SxV");
        h_.channels.push_back(info);
    }
    if (cur.offset() != size)
        throw std::runtime_error(path_ + ": " + std::to_string(size - cur.offset()) +
                                 " unexpected bytes after the last channel (at byte " + std::to_string(cur.offset()) + ")");

    // U is nL * nV x k per channel: small and independent of the texel count.
    u_.resize(h_.channels.size());
    for (size_t c = 0; c < h_.channels.size(); ++c) {
        const auto& info = h_.channels[c];
        std::vector<uint8_t> raw(rows * info.k * info.scalar_size);
        file_.seekg(std::streamoff(info.u_offset));
        if (!file_.read(reinterpret_cast<char*>(raw.data()), std::streamsize(raw.size())))
            throw std::runtime_error(path_ + ": read error in channel " + std::to_string(c) + " U");
        u_[c].resize(rows * info.k);
        for (size_t i = 0; i < u_[c].size(); ++i) u_[c][i] = scalar_at(raw.data() + i * info.scalar_size, info.scalar_size);
    }
}

BonnBtfSource::~BonnBtfSource() = default;

std::string BonnBtfSource::describe() const {
    return path_ + " (DFMF v" + std::to_string(h_.version) + ", " + std::to_string(h_.width) + "x" +
           std::to_string(h_.height) + " texels, " + std::to_string(h_.lights.size()) + " lights x " +
           std::to_string(h_.views.size()) + " views, colour model " + std::to_string(h_.colour_model) + ")";
}

void BonnBtfSource::read_sxv(int c, uint32_t x0, uint32_t y, uint32_t n, float* out) const {
    const auto& info = h_.channels[c];
    const uint64_t row = uint64_t(y) * h_.width + x0;
    raw_.resize(uint64_t(n) * info.k * info.scalar_size);
    file_.clear();
    file_.seekg(std::streamoff(info.sxv_offset + row * info.k * info.scalar_size));
    if (!file_.read(reinterpret_cast<char*>(raw_.data()), std::streamsize(raw_.size())))
        throw std::runtime_error(path_ + ": read error in channel " + std::to_string(c) + " SxV");
    for (uint64_t i = 0; i < uint64_t(n) * info.k; ++i) out[i] = scalar_at(raw_.data() + i * info.scalar_size, info.scalar_size);
}

// btflib's undecorrelate, then the cosine flag.
void BonnBtfSource::to_rgb(const float c[3], uint32_t l, float rgb[3]) const {
    const float eps = 1e-5f;
    float yuv[3];
    switch (h_.colour_model) {
        case 0: rgb[0] = c[0]; rgb[1] = c[1]; rgb[2] = c[2]; break;
        case 1: yuv_to_rgb(c, rgb); break;
        case 3:
            for (int j = 0; j < 3; ++j)
                rgb[j] = c[0] * h_.colour_matrix[0 * 3 + j] + c[1] * h_.colour_matrix[1 * 3 + j] +
                         c[2] * h_.colour_matrix[2 * 3 + j] + h_.colour_mean[j];
            break;
        case 4:
            rgb[0] = c[0] + c[1] - c[2];
            rgb[1] = c[0] + c[2];
            rgb[2] = c[0] - c[1] - c[2];
            break;
        case 9:
            yuv[0] = std::exp(c[0]) - eps; yuv[1] = c[1]; yuv[2] = c[2];
            yuv_to_rgb(yuv, rgb);
            break;
        case 10: {
            const float ln_eps = std::log(eps);
            yuv[0] = std::exp(c[0]) - eps;
            yuv[1] = std::copysign(std::exp(std::abs(c[1]) + ln_eps), c[1]);
            yuv[2] = std::copysign(std::exp(std::abs(c[2]) + ln_eps), c[2]);
            // sign(0) = 0 in btflib
            if (c[1] == 0) yuv[1] = 0;
            if (c[2] == 0) yuv[2] = 0;
            yuv_to_rgb(yuv, rgb);
            break;
        }
        case 11:
            yuv[0] = std::exp(c[0]) - eps;
            yuv[1] = c[1] * (yuv[0] + eps);
            yuv[2] = c[2] * (yuv[0] + eps);
            yuv_to_rgb(yuv, rgb);
            break;
        default:  // 12
            for (int j = 0; j < 3; ++j) rgb[j] = std::exp(c[j]) - eps;
            break;
    }
    if (h_.cosine_flag) {
        const float ct = std::cos(h_.lights[l].theta);
        for (int j = 0; j < 3; ++j) rgb[j] /= ct;
    }
}

uint64_t BonnBtfSource::multiply_adds() const {
    uint64_t n = 0;
    for (const auto& c : h_.channels) n += uint64_t(c.k) * c.rows * c.cols;
    return n;
}

// The former path: per value a dot product over the k components, in double.
void BonnBtfSource::decode_scalar(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows,
                                  float* out) const {
    const uint32_t W = h_.width, H = h_.height, nL = uint32_t(h_.lights.size());
    const int64_t cx0 = std::clamp<int64_t>(x0, 0, W - 1), cx1 = std::clamp<int64_t>(x0 + int64_t(w) - 1, 0, W - 1);
    const uint32_t span = uint32_t(cx1 - cx0 + 1);
    const size_t np = rows.size(), plane = size_t(w) * h;
    std::vector<float> sxv[3];
    for (uint32_t ty = 0; ty < h; ++ty) {
        const uint32_t cy = uint32_t(std::clamp<int64_t>(y0 + ty, 0, H - 1));
        for (int c = 0; c < 3; ++c) {
            sxv[c].resize(size_t(span) * h_.channels[c].k);
            read_sxv(c, uint32_t(cx0), cy, span, sxv[c].data());
        }
        for (uint32_t tx = 0; tx < w; ++tx) {
            const uint32_t i = uint32_t(std::clamp<int64_t>(x0 + tx, 0, W - 1) - cx0);
            for (size_t p = 0; p < np; ++p) {
                float c3[3];
                for (int c = 0; c < 3; ++c) {
                    const uint32_t k = h_.channels[c].k;
                    const float* u = u_[c].data() + uint64_t(rows[p]) * k;
                    const float* s = sxv[c].data() + size_t(i) * k;
                    double acc = 0;
                    for (uint32_t q = 0; q < k; ++q) acc += double(u[q]) * s[q];
                    c3[c] = float(acc);
                }
                float rgb[3];
                to_rgb(c3, rows[p] % nL, rgb);
                for (int c = 0; c < 3; ++c) out[(size_t(c) * np + p) * plane + size_t(ty) * w + tx] = rgb[c];
            }
        }
    }
}

// Texels are taken in tiles of consecutive region indices t = ty * w + tx (so a tile's output columns
// are contiguous in every row of out). Per tile and channel the SxV rows of its (edge-clamped) texels
// are gathered into S (tile x k) and one product C = U_rows * S^T is written straight into out; the
// colour model and cosine flag are then undone per value, in parallel over the pairs.
void BonnBtfSource::decode_gemm(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows,
                                float* out) const {
    const uint32_t W = h_.width, H = h_.height, nL = uint32_t(h_.lights.size());
    const uint64_t np = rows.size(), plane = uint64_t(w) * h;
    if (np == 0 || plane == 0) return;
    if (plane > uint64_t(INT32_MAX) || np > uint64_t(INT32_MAX))
        throw std::runtime_error(path_ + ": region of " + std::to_string(plane) + " texels is too large for one read");
    const uint64_t all_rows = uint64_t(nL) * h_.views.size();
    bool identity = np == all_rows;
    for (uint64_t p = 0; identity && p < np; ++p) identity = rows[p] == p;
    uint32_t kmax = 0;
    for (const auto& ch : h_.channels) kmax = std::max(kmax, ch.k);
    // S of a tile: at most 4 MiB of floats per channel, at least one texel.
    const uint64_t tile = std::clamp<uint64_t>(opt_.tile_texels ? opt_.tile_texels : (uint64_t(1) << 20) / kmax, 1, plane);
    const BlasThreads bt{int(opt_.threads)};
    const bool linear = h_.colour_model == 0 && !h_.cosine_flag;

    for (uint64_t t0 = 0; t0 < plane; t0 += tile) {
        const uint64_t nt = std::min(tile, plane - t0);
        for (int c = 0; c < 3; ++c) {
            const uint32_t k = h_.channels[c].k;
            s_.resize(nt * k);
            // Gather: one file read per region row the tile touches.
            for (uint64_t t = t0; t < t0 + nt;) {
                const uint32_t ty = uint32_t(t / w), ta = uint32_t(t % w);
                const uint32_t tb = uint32_t(std::min<uint64_t>(w, ta + (t0 + nt - t)));  // [ta, tb) of this row
                const uint32_t cy = uint32_t(std::clamp<int64_t>(y0 + ty, 0, H - 1));
                const int64_t ca = std::clamp<int64_t>(x0 + ta, 0, W - 1), cb = std::clamp<int64_t>(x0 + tb - 1, 0, W - 1);
                const uint32_t span = uint32_t(cb - ca + 1);
                row_.resize(size_t(span) * k);
                read_sxv(c, uint32_t(ca), cy, span, row_.data());
                for (uint32_t tx = ta; tx < tb; ++tx) {
                    const uint64_t i = uint64_t(std::clamp<int64_t>(x0 + tx, 0, W - 1) - ca);
                    std::copy_n(row_.data() + i * k, k, s_.data() + (t - t0 + (tx - ta)) * k);
                }
                t += tb - ta;
            }
            const float* A = u_[c].data();
            if (!identity) {
                ug_.resize(np * k);
                for (uint64_t p = 0; p < np; ++p) std::copy_n(u_[c].data() + uint64_t(rows[p]) * k, k, ug_.data() + p * k);
                A = ug_.data();
            }
            float* C = out + uint64_t(c) * np * plane + t0;
            cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(np), int(nt), int(k), 1.f, A, int(k), s_.data(),
                        int(k), 0.f, C, int(plane));
        }
        if (linear) continue;
        parallel_chunks(np, opt_.threads, [&](uint64_t pa, uint64_t pb) {
            for (uint64_t p = pa; p < pb; ++p) {
                const uint32_t l = rows[p] % nL;
                float* r0 = out + p * plane + t0;
                float* r1 = r0 + np * plane;
                float* r2 = r1 + np * plane;
                for (uint64_t t = 0; t < nt; ++t) {
                    const float c3[3] = {r0[t], r1[t], r2[t]};
                    float rgb[3];
                    to_rgb(c3, l, rgb);
                    r0[t] = rgb[0];
                    r1[t] = rgb[1];
                    r2[t] = rgb[2];
                }
            }
        });
    }
}

void BonnBtfSource::decode(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows,
                           float* out) const {
    if (opt_.decode == DfmfDecode::scalar) decode_scalar(x0, y0, w, h, rows, out);
    else decode_gemm(x0, y0, w, h, rows, out);
}

void BonnBtfSource::read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const {
    const uint32_t nL = uint32_t(h_.lights.size()), nV = uint32_t(h_.views.size());
    // U row v * nL + l, in order, matches out[(((c * nV + v) * nL + l) * h + ty) * w + tx].
    std::vector<uint32_t> rows(size_t(nL) * nV);
    for (size_t r = 0; r < rows.size(); ++r) rows[r] = uint32_t(r);
    decode(x0, y0, w, h, rows, out);
}

void BonnBtfSource::read_image(uint32_t l, uint32_t v, float* out) const {
    if (l >= h_.lights.size() || v >= h_.views.size())
        throw std::runtime_error(path_ + ": light " + std::to_string(l) + " / view " + std::to_string(v) + " out of range");
    const std::vector<uint32_t> rows{uint32_t(v * h_.lights.size() + l)};
    // Bands of image rows: each band needs only its SxV rows, and with one pair the output layout
    // out[(c * height + y) * width + x] is the region layout of the band.
    const uint32_t band = std::max<uint32_t>(1, std::min<uint32_t>(h_.height, 256 * 1024 / h_.width));
    std::vector<float> buf(size_t(3) * band * h_.width);
    for (uint32_t y = 0; y < h_.height; y += band) {
        const uint32_t bh = std::min(band, h_.height - y);
        const size_t n = size_t(bh) * h_.width;
        decode(0, y, h_.width, bh, rows, buf.data());
        for (int c = 0; c < 3; ++c)
            std::copy_n(buf.data() + size_t(c) * n, n, out + (size_t(c) * h_.height + y) * h_.width);
    }
}

}  // namespace btfz::io
