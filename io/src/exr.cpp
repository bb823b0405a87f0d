// EXR reading/writing via OpenEXR's scanline API with float slices.
#include "btfz/io/exr.hpp"

#include <stdexcept>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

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

ExrImage read_exr_rgb(const std::string& path) {
    ExrImage img;
    try {
        Imf::InputFile file(path.c_str());
        const Imath::Box2i dw = file.header().dataWindow();
        img.width = uint32_t(dw.max.x - dw.min.x + 1);
        img.height = uint32_t(dw.max.y - dw.min.y + 1);
        img.channels = {"R", "G", "B"};
        for (const auto& c : img.channels)
            if (!file.header().channels().findChannel(c))
                throw std::runtime_error("no channel '" + c + "' (RGB float images are expected)");
        img.data.assign(size_t(3) * img.width * img.height, 0.f);
        Imf::FrameBuffer fb;
        const size_t plane = size_t(img.width) * img.height;
        for (size_t c = 0; c < 3; ++c) {
            // OpenEXR addresses slices by absolute pixel coordinates; shift the base by the window origin.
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

}  // namespace btfz::io
