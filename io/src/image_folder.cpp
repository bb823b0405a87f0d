// Image-folder source and writer: EXR per (light, view) pair plus a JSON index.
#include "btfz/io/image_folder.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "btfz/io/directions.hpp"
#include "btfz/io/exr.hpp"
#include "json.hpp"

namespace btfz::io {
namespace fs = std::filesystem;

namespace {
// One band of rows of every image (pairs x width x rows x 12 bytes): 1.1 GB for 151 x 151 pairs of a
// 400-texel-wide material with 10-row patches. Beyond it each read opens every image again (slow, bounded).
constexpr uint64_t kBandBudget = 1280ull << 20;

[[noreturn]] void bad(const std::string& index, const std::string& what) {
    throw std::runtime_error(index + ": " + what);
}

const json::Value& need(const json::Value& obj, const std::string& key, json::Value::Type t, const std::string& index,
                        const std::string& where) {
    const json::Value* v = obj.find(key);
    if (!v) bad(index, where + "missing key '" + key + "'");
    if (v->type != t) bad(index, where + "key '" + key + "' has the wrong type");
    return *v;
}

void only_keys(const json::Value& obj, std::initializer_list<const char*> keys, const std::string& index,
               const std::string& where) {
    for (const auto& kv : obj.obj) {
        bool ok = false;
        for (const char* k : keys) ok |= kv.first == k;
        if (!ok) bad(index, where + "unknown key '" + kv.first + "'");
    }
}

uint32_t need_uint(const json::Value& obj, const std::string& key, const std::string& index, const std::string& where,
                   double max) {
    const double d = need(obj, key, json::Value::Number, index, where).num;
    if (!(d >= 0 && d <= max) || d != std::floor(d))
        bad(index, where + "key '" + key + "' is not an integer in 0.." + std::to_string(uint64_t(max)));
    return uint32_t(d);
}

std::vector<Direction> directions(const json::Value& root, const std::string& key, const std::string& index) {
    const json::Value& arr = need(root, key, json::Value::Array, index, "");
    std::vector<Direction> out;
    for (size_t i = 0; i < arr.arr.size(); ++i) {
        const std::string where = key + "[" + std::to_string(i) + "]: ";
        const json::Value& d = arr.arr[i];
        if (d.type != json::Value::Object) bad(index, where + "is not an object {theta, phi}");
        only_keys(d, {"theta", "phi"}, index, where);
        out.push_back(Direction{float(need(d, "theta", json::Value::Number, index, where).num),
                                float(need(d, "phi", json::Value::Number, index, where).num)});
    }
    validate_directions(out, index + ": key '" + key + "'");
    return out;
}
}  // namespace

ImageFolderSource::ImageFolderSource(const std::string& dir) : dir_(dir) {
    const std::string index = (fs::path(dir) / kImageIndexName).string();
    std::ifstream f(index, std::ios::binary);
    if (!f) throw std::runtime_error(dir + ": not an image folder (cannot open " + kImageIndexName + ")");
    std::stringstream ss;
    ss << f.rdbuf();
    const json::Value root = json::parse(ss.str(), index);
    if (root.type != json::Value::Object) bad(index, "the index is not a JSON object");
    only_keys(root, {"format", "version", "width", "height", "lights", "views", "images"}, index, "");
    if (need(root, "format", json::Value::String, index, "").str != "btfz-images")
        bad(index, "key 'format' is not \"btfz-images\"");
    if (need_uint(root, "version", index, "", 1e9) != 1) bad(index, "key 'version': only version 1 is known");
    width_ = need_uint(root, "width", index, "", 1 << 20);
    height_ = need_uint(root, "height", index, "", 1 << 20);
    if (!width_ || !height_) bad(index, "keys 'width'/'height' must be at least 1");
    lights_ = directions(root, "lights", index);
    views_ = directions(root, "views", index);

    const size_t nL = lights_.size(), nV = views_.size();
    files_.assign(nL * nV, std::string());
    const json::Value& images = need(root, "images", json::Value::Array, index, "");
    for (size_t i = 0; i < images.arr.size(); ++i) {
        const std::string where = "images[" + std::to_string(i) + "]: ";
        const json::Value& e = images.arr[i];
        if (e.type != json::Value::Object) bad(index, where + "is not an object {light, view, file}");
        only_keys(e, {"light", "view", "file"}, index, where);
        const uint32_t l = need_uint(e, "light", index, where, 1e9), v = need_uint(e, "view", index, where, 1e9);
        if (l >= nL || v >= nV)
            bad(index, where + "light " + std::to_string(l) + " / view " + std::to_string(v) + " outside the " +
                           std::to_string(nL) + " x " + std::to_string(nV) + " directions");
        const std::string& name = need(e, "file", json::Value::String, index, where).str;
        if (name.empty() || fs::path(name).is_absolute() || name.find("..") != std::string::npos)
            bad(index, where + "key 'file' must be a relative name inside the folder");
        std::string& slot = files_[size_t(v) * nL + l];
        if (!slot.empty()) bad(index, where + "light " + std::to_string(l) + " / view " + std::to_string(v) + " is listed twice");
        slot = (fs::path(dir) / name).string();
    }
    for (size_t v = 0; v < nV; ++v)
        for (size_t l = 0; l < nL; ++l) {
            const std::string& p = files_[v * nL + l];
            if (p.empty()) bad(index, "key 'images' has no image for light " + std::to_string(l) + " / view " + std::to_string(v));
            std::error_code ec;
            if (!fs::is_regular_file(p, ec)) throw std::runtime_error(p + ": missing image (listed in " + index + ")");
            uint32_t w = 0, h = 0;
            exr_rgb_size(p, w, h);
            if (w != width_ || h != height_)
                throw std::runtime_error(p + ": image is " + std::to_string(w) + "x" + std::to_string(h) + ", but " +
                                         index + " says width x height = " + std::to_string(width_) + "x" +
                                         std::to_string(height_));
        }
}

std::string ImageFolderSource::describe() const {
    return dir_ + " (image folder, " + std::to_string(width_) + "x" + std::to_string(height_) + " texels, " +
           std::to_string(lights_.size()) + " lights x " + std::to_string(views_.size()) + " views)";
}

void ImageFolderSource::read_rgb(int64_t x0, int64_t y0, uint32_t w, uint32_t h, float* out) const {
    const int64_t W = width_, H = height_;
    const uint32_t ry0 = uint32_t(std::clamp<int64_t>(y0, 0, H - 1));
    const uint32_t ry1 = uint32_t(std::clamp<int64_t>(y0 + int64_t(h) - 1, 0, H - 1));
    const uint32_t rows = ry1 - ry0 + 1;
    const size_t pairs = files_.size(), plane = size_t(w) * h, img_plane = size_t(W) * rows;
    const bool cache = uint64_t(pairs) * img_plane * 3 * sizeof(float) <= kBandBudget;
    std::vector<float> one;
    if (cache && !(band_rows_ == rows && band_y0_ == ry0 && !band_.empty())) {
        band_.resize(pairs * 3 * img_plane);
        band_rows_ = 0;  // invalid while filling (an exception leaves no stale band)
        for (size_t p = 0; p < pairs; ++p)
            read_exr_rgb_rows(files_[p], width_, height_, ry0, rows, band_.data() + p * 3 * img_plane);
        band_y0_ = ry0;
        band_rows_ = rows;
    }
    // Pair p = l + nL * v is also the (v, l) order of the output.
    for (size_t p = 0; p < pairs; ++p) {
        const float* src;
        if (cache) {
            src = band_.data() + p * 3 * img_plane;
        } else {
            one.resize(3 * img_plane);
            read_exr_rgb_rows(files_[p], width_, height_, ry0, rows, one.data());
            src = one.data();
        }
        for (int c = 0; c < 3; ++c)
            for (uint32_t ty = 0; ty < h; ++ty) {
                const uint32_t y = uint32_t(std::clamp<int64_t>(y0 + ty, 0, H - 1)) - ry0;
                for (uint32_t tx = 0; tx < w; ++tx) {
                    const int64_t x = std::clamp<int64_t>(x0 + tx, 0, W - 1);
                    out[(size_t(c) * pairs + p) * plane + size_t(ty) * w + tx] = src[(size_t(c) * rows + y) * W + x];
                }
            }
    }
}

void ImageFolderSource::read_image(uint32_t l, uint32_t v, float* out) const {
    if (l >= lights_.size() || v >= views_.size())
        throw std::runtime_error(dir_ + ": light " + std::to_string(l) + " / view " + std::to_string(v) + " out of range");
    read_exr_rgb_rows(file(l, v), width_, height_, 0, height_, out);
}

void write_image_folder(const Source& src, const std::string& dir) {
    std::error_code ec;
    if (fs::exists(dir, ec)) throw std::runtime_error(dir + ": already exists (not overwriting)");
    const std::string tmp = dir + ".tmp-partial";
    fs::remove_all(tmp, ec);
    fs::create_directories(tmp, ec);
    if (ec) throw std::runtime_error(tmp + ": cannot create folder (" + ec.message() + ")");
    try {
        const uint32_t W = src.width(), H = src.height();
        const uint32_t nL = uint32_t(src.lights().size()), nV = uint32_t(src.views().size());
        std::ostringstream js;
        js.precision(9);
        js << "{\n  \"format\": \"btfz-images\",\n  \"version\": 1,\n  \"width\": " << W << ",\n  \"height\": " << H;
        auto dirs = [&](const char* key, const std::vector<Direction>& d) {
            js << ",\n  \"" << key << "\": [";
            for (size_t i = 0; i < d.size(); ++i)
                js << (i ? ", " : "") << "{\"theta\": " << d[i].theta << ", \"phi\": " << d[i].phi << "}";
            js << "]";
        };
        dirs("lights", src.lights());
        dirs("views", src.views());
        js << ",\n  \"images\": [\n";
        ExrImage img;
        img.width = W;
        img.height = H;
        img.channels = {"R", "G", "B"};
        img.data.resize(size_t(3) * W * H);
        for (uint32_t v = 0; v < nV; ++v)
            for (uint32_t l = 0; l < nL; ++l) {
                char name[64];
                std::snprintf(name, sizeof name, "l%03u_v%03u.exr", l, v);
                src.read_image(l, v, img.data.data());
                write_exr((fs::path(tmp) / name).string(), img);
                js << "    {\"light\": " << l << ", \"view\": " << v << ", \"file\": " << json::quote(name) << "}"
                   << (l + 1 == nL && v + 1 == nV ? "\n" : ",\n");
            }
        js << "  ]\n}\n";
        std::ofstream f(fs::path(tmp) / kImageIndexName, std::ios::binary);
        f << js.str();
        f.close();
        if (!f) throw std::runtime_error(dir + ": cannot write the index");
        fs::rename(tmp, dir, ec);
        if (ec) throw std::runtime_error(dir + ": cannot move the finished folder into place (" + ec.message() + ")");
    } catch (...) {
        fs::remove_all(tmp, ec);
        throw;
    }
}

}  // namespace btfz::io
