// A test-only writer of Bonn DFMF .btf files that follows Bonn's DFMF layout (btflib) field by field,
// independent of the reader in io/src/bonn_btf.cpp.
#pragma once

#include <cstring>
#include <string>
#include <vector>

#include "btfz/half.hpp"
#include "btfz/model.hpp"
#include "test_helpers.hpp"

namespace btfz_test {

struct DfmfChannel {
    uint8_t scalar_size = 4;
    uint32_t k = 1;
    std::vector<double> U;    // (nL * nV) x k, row-major, row = v * nL + l
    std::vector<double> SxV;  // (W * H) x k, row-major, row = y * W + x
};

struct DfmfFile {
    bool rotations_flag = true;
    uint32_t version = 4;
    uint32_t cosine_flag = 0;
    int32_t colour_model = 0;
    float mean[3] = {0, 0, 0};
    float matrix[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    uint32_t width = 1, height = 1;
    std::vector<btfz::Direction> lights, views;
    std::vector<DfmfChannel> channels;
    int32_t meta_size_delta = 0;  // corrupts the meta size field

    // The value the file stores for a factor (after rounding to the scalar type).
    static double stored(double v, uint8_t size) {
        if (size == 2) return btfz::half_to_float(btfz::float_to_half(float(v)));
        if (size == 4) return float(v);
        return v;
    }
    double channel_value(int c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
        const DfmfChannel& ch = channels[c];
        double s = 0;
        for (uint32_t q = 0; q < ch.k; ++q)
            s += stored(ch.U[(size_t(v) * lights.size() + l) * ch.k + q], ch.scalar_size) *
                 stored(ch.SxV[(size_t(y) * width + x) * ch.k + q], ch.scalar_size);
        return s;
    }

    std::vector<uint8_t> bytes() const {
        Bytes b;
        b.raw(rotations_flag ? "!DFMF08FCR" : "!DFMF08FC", rotations_flag ? 10 : 9);
        Bytes meta;
        meta.put(version);
        for (const char* s : {"test setup", "test sensor", "test light"}) {
            char f[80] = {0};
            std::strncpy(f, s, 79);
            meta.raw(f, 80);
        }
        meta.put(12.5f);
        for (int i = 0; i < 3; ++i) meta.put(1.f);
        if (version > 1) meta.put(cosine_flag);
        if (version > 2) {
            const std::string xml = "<btf/>";
            meta.put(uint32_t(xml.size())).raw(xml.data(), xml.size());
        }
        if (version > 3) {
            meta.put(uint32_t(channels.size()));
            for (size_t c = 0; c < channels.size(); ++c) {
                const std::string n(1, "XYZ"[c % 3]);
                meta.put(uint32_t(n.size())).raw(n.data(), n.size());
            }
        }
        b.put(uint32_t(meta.b.size() + 4 + meta_size_delta));
        b.raw(meta.b.data(), meta.b.size());
        b.put(uint32_t(views.size()));
        for (const auto& v : views) {
            b.put(v.theta).put(v.phi).put(uint32_t(lights.size()));
            for (const auto& l : lights) b.put(l.theta).put(l.phi);
        }
        b.put(width).put(height);
        if (rotations_flag) b.put(uint32_t(0));
        uint32_t kmax = 0;
        for (const auto& c : channels) kmax = std::max(kmax, c.k);
        b.put(kmax).put(colour_model);
        for (float m : mean) b.put(m);
        for (float m : matrix) b.put(m);
        auto scalar = [&](double v, uint8_t size) {
            if (size == 2) b.put(btfz::float_to_half(float(v)));
            else if (size == 4) b.put(float(v));
            else b.put(v);
        };
        for (const auto& c : channels) {
            b.put(c.scalar_size).put(c.k).put(uint32_t(lights.size() * views.size())).put(width * height);
            for (uint32_t q = 0; q < c.k; ++q) scalar(1.0 + q, c.scalar_size);  // S: never applied
            for (double v : c.U) scalar(v, c.scalar_size);
            for (double v : c.SxV) scalar(v, c.scalar_size);
        }
        return b.b;
    }
};

}  // namespace btfz_test
