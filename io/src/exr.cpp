// EXR reading/writing via OpenEXR's scanline API with float slices.
#include "btfz/io/exr.hpp"

#include <stdexcept>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>

#include "btfz/io/atomic_file.hpp"

namespace btfz::io {

void write_exr(const std::string& path, const ExrImage& img) {
    if (img.width == 0 || img.height == 0 || img.channels.empty() ||
        img.data.size() != size_t(img.width) * img.height * img.channels.size())
        throw std::runtime_error(path + ": internal error, image buffer does not match its size");
    AtomicOutput out(path);
    try {
        Imf::Header header(int(img.width), int(img.height));
        header.compression() = Imf::ZIP_COMPRESSION;
        for (const auto& kv : img.attributes) header.insert(kv.first, Imf::StringAttribute(kv.second));
        Imf::FrameBuffer fb;
        const size_t plane = size_t(img.width) * img.height;
        for (size_t c = 0; c < img.channels.size(); ++c) {
            header.channels().insert(img.channels[c], Imf::Channel(Imf::FLOAT));
            fb.insert(img.channels[c], Imf::Slice(Imf::FLOAT, (char*)(img.data.data() + c * plane), sizeof(float),
                                                  sizeof(float) * img.width));
        }
        Imf::OutputFile file(out.temp_path().c_str(), header);
        file.setFrameBuffer(fb);
        file.writePixels(int(img.height));
    } catch (const std::exception& e) {
        throw std::runtime_error(path + ": cannot write EXR (" + e.what() + ")");
    }
    out.commit();
}

namespace {
void check_rgb(const Imf::Header& h) {
    for (const char* c : {"R", "G", "B"})
        if (!h.channels().findChannel(c))
            throw std::runtime_error(std::string("no channel '") + c + "' (RGB float images are expected)");
}
}  // namespace

void exr_rgb_size(const std::string& path, uint32_t& width, uint32_t& height) {
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        width = uint32_t(dw.max.x - dw.min.x + 1);
        height = uint32_t(dw.max.y - dw.min.y + 1);
        check_rgb(file.header());
    } catch (const std::exception& e) {
        throw std::runtime_error(path + ": cannot read EXR (" + e.what() + ")");
    }
}

void read_exr_rgb_rows(const std::string& path, uint32_t width, uint32_t height, uint32_t y0, uint32_t rows,
                       float* out) {
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        const uint32_t w = uint32_t(dw.max.x - dw.min.x + 1), h = uint32_t(dw.max.y - dw.min.y + 1);
        if (w != width || h != height)
            throw std::runtime_error("image is " + std::to_string(w) + "x" + std::to_string(h) + ", expected " +
                                     std::to_string(width) + "x" + std::to_string(height));
        check_rgb(file.header());
        if (uint64_t(y0) + rows > height) throw std::runtime_error("row range outside the image");
        Imf::FrameBuffer fb;
        const size_t plane = size_t(width) * rows;
        const char* names[3] = {"R", "G", "B"};
        for (size_t c = 0; c < 3; ++c) {
            // Slices are addressed by absolute pixel coordinates: shift the base to the first row read.
            char* base = (char*)(out + c * plane) -
                         (ptrdiff_t(dw.min.x) + (ptrdiff_t(dw.min.y) + ptrdiff_t(y0)) * ptrdiff_t(width)) *
                             ptrdiff_t(sizeof(float));
            fb.insert(names[c], Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * width));
        }
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y + int(y0), dw.min.y + int(y0 + rows) - 1);
    } catch (const std::exception& e) {
        throw std::runtime_error(path + ": cannot read EXR (" + e.what() + ")");
    }
}

ExrImage read_exr(const std::string& path) {
    ExrImage img;
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        img.width = uint32_t(dw.max.x - dw.min.x + 1);
        img.height = uint32_t(dw.max.y - dw.min.y + 1);
        for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it)
            img.channels.push_back(it.name());
        const size_t plane = size_t(img.width) * img.height;
        img.data.assign(img.channels.size() * plane, 0.f);
        Imf::FrameBuffer fb;
        for (size_t c = 0; c < img.channels.size(); ++c) {
            char* base = (char*)(img.data.data() + c * plane) -
                         (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * ptrdiff_t(img.width)) * ptrdiff_t(sizeof(float));
            fb.insert(img.channels[c], Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * img.width));
        }
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
    } catch (const std::exception& e) {
        throw std::runtime_error(path + ": cannot read EXR (" + e.what() + ")");
    }
    return img;
}

ExrImage read_exr_rgb(const std::string& path) {
    ExrImage img;
    exr_rgb_size(path, img.width, img.height);
    img.channels = {"R", "G", "B"};
    img.data.assign(size_t(3) * img.width * img.height, 0.f);
    read_exr_rgb_rows(path, img.width, img.height, 0, img.height, img.data.data());
    return img;
}

}  // namespace btfz::io
