// Tone-mapped sRGB pictures through libpng (see picture.hpp).
#include "picture.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cerrno>
#include <csetjmp>
#include <cstring>
#include <cstdio>
#include <stdexcept>

#include "btfz/format.hpp"
#include "btfz/io/atomic_file.hpp"
#include "btfz/io/source.hpp"

namespace btfz::cmd {

void Picture::paste(const Picture& p, uint32_t x0, uint32_t y0) {
    for (uint32_t y = 0; y < p.height && y0 + y < height; ++y)
        for (uint32_t x = 0; x < p.width && x0 + x < width; ++x)
            for (int c = 0; c < 3; ++c)
                rgb[3 * (size_t(y0 + y) * width + x0 + x) + c] = p.rgb[3 * (size_t(y) * p.width + x) + c];
}

Picture upscale(const Picture& p, uint32_t k) {
    if (k <= 1) return p;
    Picture o(p.width * k, p.height * k);
    for (uint32_t y = 0; y < o.height; ++y)
        for (uint32_t x = 0; x < o.width; ++x)
            for (int c = 0; c < 3; ++c) o.rgb[3 * (size_t(y) * o.width + x) + c] = p.rgb[3 * (size_t(y / k) * p.width + x / k) + c];
    return o;
}

void write_png(const std::string& path, const Picture& p) {
    if (p.width == 0 || p.height == 0) throw std::runtime_error(path + ": empty picture");
    io::AtomicOutput out(path);
    FILE* f = std::fopen(out.temp_path().c_str(), "wb");
    if (!f) throw IoError("cannot write " + path + ": cannot create " + out.temp_path() + " (" + std::strerror(errno) + ")");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    volatile bool ok = png && info;  // read after a longjmp
    if (!ok) {
    } else if (setjmp(png_jmpbuf(png)) == 0) {  // libpng reports errors by longjmp to here
        png_init_io(png, f);
        png_set_IHDR(png, info, p.width, p.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
        png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);  // the pixels are sRGB-encoded
        png_write_info(png, info);
        for (uint32_t y = 0; y < p.height; ++y)
            png_write_row(png, const_cast<png_bytep>(&p.rgb[size_t(y) * p.width * 3]));
        png_write_end(png, nullptr);
    } else {
        ok = false;
    }
    png_destroy_write_struct(png ? &png : nullptr, info ? &info : nullptr);
    if (std::fclose(f) != 0) ok = false;
    if (!ok) throw std::runtime_error(path + ": writing the PNG failed");
    out.commit();
}

bool is_png_path(const std::string& path) {
    if (path.size() < 4) return false;
    std::string e = path.substr(path.size() - 4);
    for (auto& c : e) c = char(std::tolower((unsigned char)c));
    return e == ".png";
}

float auto_exposure(const float* planar_rgb, uint64_t texels) {
    std::vector<float> m(texels);
    for (uint64_t t = 0; t < texels; ++t) {
        const float v = std::max({planar_rgb[t], planar_rgb[texels + t], planar_rgb[2 * texels + t]});
        m[t] = std::isfinite(v) ? v : 0.f;
    }
    if (m.empty()) return 1.f;
    const size_t k = std::min<size_t>(m.size() - 1, size_t(0.995 * double(m.size())));
    std::nth_element(m.begin(), m.begin() + k, m.end());
    return m[k] > 0 && std::isfinite(1.f / m[k]) ? 1.f / m[k] : 1.f;
}

namespace {
uint8_t srgb8(float linear) {
    if (!(linear > 0)) return 0;  // also NaN
    if (linear >= 1) return 255;
    const float s = linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1 / 2.4f) - 0.055f;
    return uint8_t(std::lround(s * 255));
}
// Black (0) -> red (1/3) -> yellow (2/3) -> white (1).
void ramp(float u, uint8_t* o) {
    u = std::isfinite(u) ? std::clamp(u, 0.f, 1.f) : 1.f;
    const float r = std::min(1.f, 3 * u), g = std::clamp(3 * u - 1, 0.f, 1.f), b = std::clamp(3 * u - 2, 0.f, 1.f);
    o[0] = uint8_t(std::lround(255 * r));
    o[1] = uint8_t(std::lround(255 * g));
    o[2] = uint8_t(std::lround(255 * b));
}
}  // namespace

Picture tone_map(const float* planar_rgb, uint32_t w, uint32_t h, float exposure) {
    Picture p(w, h);
    const uint64_t n = uint64_t(w) * h;
    for (uint64_t t = 0; t < n; ++t)
        for (int c = 0; c < 3; ++c) p.rgb[3 * t + c] = srgb8(planar_rgb[c * n + t] * exposure);
    return p;
}

Picture error_heatmap(const float* a, const float* b, uint32_t w, uint32_t h, float& scale) {
    const uint64_t n = uint64_t(w) * h;
    std::vector<float> e(n);
    float peak = 0;
    for (uint64_t t = 0; t < n; ++t) {
        float s = 0;
        for (int c = 0; c < 3; ++c) s += std::fabs(a[c * n + t] - b[c * n + t]);
        e[t] = s;
        if (std::isfinite(s)) peak = std::max(peak, s);
    }
    if (!(scale > 0)) scale = peak > 0 ? peak : 1.f;
    Picture p(w, h);
    for (uint64_t t = 0; t < n; ++t) ramp(e[t] / scale, &p.rgb[3 * t]);
    return p;
}

Picture colour_bar(uint32_t w, uint32_t h) {
    Picture p(w, h);
    for (uint32_t y = 0; y < h; ++y) {
        uint8_t c[3];
        ramp(h > 1 ? float(h - 1 - y) / float(h - 1) : 1.f, c);
        for (uint32_t x = 0; x < w; ++x)
            for (int k = 0; k < 3; ++k) p.rgb[3 * (size_t(y) * w + x) + k] = c[k];
    }
    return p;
}

// 8-bit grey PNG through libpng, written to a temporary renamed into place.
void write_png_grey(const std::string& path, uint32_t w, uint32_t h, const std::vector<uint8_t>& px) {
    io::AtomicOutput out(path);
    FILE* f = std::fopen(out.temp_path().c_str(), "wb");
    if (!f) throw std::runtime_error(path + ": cannot write (" + std::strerror(errno) + ")");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    volatile bool ok = png && info;  // read after a longjmp
    if (!ok) {
        // nothing to write with
    } else if (setjmp(png_jmpbuf(png)) == 0) {  // libpng reports errors by longjmp to here
        png_init_io(png, f);
        png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                     PNG_FILTER_TYPE_DEFAULT);
        png_write_info(png, info);
        for (uint32_t y = 0; y < h; ++y) png_write_row(png, const_cast<png_bytep>(&px[size_t(y) * w]));
        png_write_end(png, nullptr);
    } else {
        ok = false;
    }
    png_destroy_write_struct(png ? &png : nullptr, info ? &info : nullptr);
    ok = (std::fclose(f) == 0) && ok;
    if (!ok) throw std::runtime_error(path + ": writing the PNG failed");
    out.commit();
}

namespace {

// Box-filter shrink of a planar RGB image by an integer factor (the contact sheet's thumbnails).
std::vector<float> shrink(const std::vector<float>& in, uint32_t W, uint32_t H, uint32_t f, uint32_t& w, uint32_t& h) {
    w = std::max<uint32_t>(1, W / f);
    h = std::max<uint32_t>(1, H / f);
    std::vector<float> o(size_t(3) * w * h, 0.f);
    const size_t plane = size_t(W) * H, oplane = size_t(w) * h;
    for (int c = 0; c < 3; ++c)
        for (uint32_t y = 0; y < h; ++y)
            for (uint32_t x = 0; x < w; ++x) {
                double s = 0;
                uint32_t n = 0;
                for (uint32_t dy = 0; dy < f && y * f + dy < H; ++dy)
                    for (uint32_t dx = 0; dx < f && x * f + dx < W; ++dx, ++n) s += in[c * plane + size_t(y * f + dy) * W + x * f + dx];
                o[c * oplane + size_t(y) * w + x] = n ? float(s / n) : 0.f;
            }
    return o;
}

// n indices spread evenly over 0..count-1 (all of them when count <= n).
std::vector<uint32_t> spread(size_t count, uint32_t n) {
    std::vector<uint32_t> r;
    if (count <= n) {
        for (uint32_t i = 0; i < count; ++i) r.push_back(i);
    } else {
        for (uint32_t i = 0; i < n; ++i) r.push_back(uint32_t(n == 1 ? 0 : (uint64_t(i) * (count - 1)) / (n - 1)));
    }
    return r;
}

}  // namespace

// A grid of light/view pairs, one tone-mapped thumbnail per pair: rows are lights, columns views,
// both spread evenly over the tables; one exposure for the whole sheet, so brightness compares.
Picture contact_sheet(const io::Source& src, uint32_t grid, uint32_t thumb, std::vector<uint32_t>& ls, std::vector<uint32_t>& vs) {
    const uint32_t W = src.width(), H = src.height();
    ls = spread(src.lights().size(), grid);
    vs = spread(src.views().size(), grid);
    const uint32_t f = std::max<uint32_t>(1, (std::max(W, H) + thumb - 1) / thumb);
    std::vector<float> img(size_t(3) * W * H);
    std::vector<std::vector<float>> small;
    uint32_t w = 0, h = 0;
    for (uint32_t l : ls)
        for (uint32_t v : vs) {
            src.read_image(l, v, img.data());
            small.push_back(shrink(img, W, H, f, w, h));
        }
    // Exposure over every thumbnail: concatenate the planes channel by channel.
    const size_t plane = size_t(w) * h;
    std::vector<float> all(3 * plane * small.size());
    for (size_t i = 0; i < small.size(); ++i)
        for (int c = 0; c < 3; ++c)
            std::copy(small[i].begin() + c * plane, small[i].begin() + (c + 1) * plane, all.begin() + c * plane * small.size() + i * plane);
    const float exposure = auto_exposure(all.data(), plane * small.size());
    // Small materials are scaled up (whole pixels) to about the thumbnail size.
    const uint32_t k = std::max<uint32_t>(1, thumb / std::max(w, h));
    const uint32_t tw = w * k, th = h * k, gap = 2;
    Picture sheet(uint32_t(vs.size()) * (tw + gap) + gap, uint32_t(ls.size()) * (th + gap) + gap, 64);
    for (size_t i = 0; i < ls.size(); ++i)
        for (size_t j = 0; j < vs.size(); ++j)
            sheet.paste(upscale(tone_map(small[i * vs.size() + j].data(), w, h, exposure), k), gap + uint32_t(j) * (tw + gap),
                        gap + uint32_t(i) * (th + gap));
    return sheet;
}

}  // namespace btfz::cmd
