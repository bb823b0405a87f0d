// Bonn BTF files, DFMF variant (Bonn's btflib layout): per colour channel a factorisation
// value(x, y, l, v) = sum_k U[v * nL + l, k] * SxV[y * width + x, k]. The small U factors are held in
// memory; SxV rows are read from the file for each requested region, so memory does not grow with the
// texel count. The file's colour model and cosine flag are undone, giving linear RGB.
//
// A region is reconstructed per channel as one matrix product, C = U * SxV_region^T (rows = light/view
// pairs, columns = texels), in float through the BLAS (OpenBLAS sgemm) on several threads; the former
// per-value dot product (double accumulation, one thread) is kept as DfmfDecode::scalar, the reference
// of the tests and of `btfz bench dfmf`.
#pragma once

#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "btfz/io/source.hpp"

namespace btfz::io {

// What the header of a DFMF file says (exposed for tests and `describe()`).
struct DfmfHeader {
    bool rotations_flag = false;  // signature ends in 'R'
    uint32_t version = 0;
    uint32_t cosine_flag = 0;
    std::vector<std::string> channel_names;
    int32_t colour_model = 0;
    float colour_mean[3] = {0, 0, 0};
    float colour_matrix[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    uint32_t width = 0, height = 0;
    std::vector<Direction> lights, views;
    struct Channel {
        uint8_t scalar_size = 4;
        uint32_t k = 0, rows = 0, cols = 0;
        uint64_t u_offset = 0, sxv_offset = 0;  // file offsets of U and SxV
    };
    std::vector<Channel> channels;
};

enum class DfmfDecode {
    gemm,    // blocks of texels through float matrix products, threaded (the default)
    scalar,  // one dot product per value, accumulated in double, one thread (the former path)
};

struct DfmfOptions {
    DfmfDecode decode = DfmfDecode::gemm;
    uint32_t threads = 0;      // 0: dfmf_threads()
    uint32_t tile_texels = 0;  // texels per product; 0: about 4 MiB of SxV floats per channel (tests set it small)
};

// Threads the DFMF reader uses by default: $BTFZ_THREADS when set (1..256), else the number of
// hardware threads -- the rule of engine::native_threads(), which io cannot call (the engine links io).
uint32_t dfmf_threads();

// The BLAS's float matrix-product rate on this machine for the reader's shape: best GFLOP/s
// (2 M N K flops per product) of cblas_sgemm C(M x N) = A(M x K) * B(N x K)^T on `threads` threads
// (0: dfmf_threads()), repeated for at least min_seconds. Checks a few entries against a double
// computation and throws std::runtime_error if one is wrong.
double dfmf_sgemm_gflops(uint32_t M, uint32_t N, uint32_t K, uint32_t threads = 0, double min_seconds = 0.5);

class BonnBtfSource : public Source {
public:
    // Parses and validates the whole layout (sizes, counts, directions, exact file length) and loads
    // the U factors; throws std::runtime_error naming the file, the field and the byte offset.
    explicit BonnBtfSource(const std::string& path, const DfmfOptions& opt = {});
    ~BonnBtfSource() override;

    uint32_t width() const override { return h_.width; }
    uint32_t height() const override { return h_.height; }
    const std::vector<Direction>& lights() const override { return h_.lights; }
    const std::vector<Direction>& views() const override { return h_.views; }
    std::string describe() const override;
    void read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const override;
    void read_image(uint32_t l, uint32_t v, float* out) const override;

    const DfmfHeader& header() const { return h_; }
    const DfmfOptions& options() const { return opt_; }
    // Multiply-adds one full pass over every value costs: sum over channels of k * rows * cols.
    uint64_t multiply_adds() const;

private:
    // SxV rows of texels [x0, x0 + n) in row y of channel c, as float, into out (n * k).
    void read_sxv(int c, uint32_t x0, uint32_t y, uint32_t n, float* out) const;
    void to_rgb(const float c[3], uint32_t l, float rgb[3]) const;
    // Values of U rows `rows` (row = v * nL + l) for the region, out[(c * rows.size() + p) * w * h + t].
    void decode_scalar(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows,
                       float* out) const;
    void decode_gemm(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows,
                     float* out) const;
    void decode(int64_t x0, int64_t y0, uint32_t w, uint32_t h, const std::vector<uint32_t>& rows, float* out) const;

    std::string path_;
    DfmfOptions opt_;
    DfmfHeader h_;
    std::vector<std::vector<float>> u_;  // per channel rows x k
    mutable std::ifstream file_;
    mutable std::vector<uint8_t> raw_;
    mutable std::vector<float> row_, s_, ug_;  // decode_gemm scratch: one SxV row span, a texel tile, gathered U
};

}  // namespace btfz::io
