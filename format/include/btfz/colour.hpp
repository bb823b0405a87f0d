// Colour transform and pre-processing of one sample (spec section 8.2), shared by the
// encoder's pre-processing (io/) and every decoder (format/ evaluator, shaders/btfz_decode.glsl).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "btfz/model.hpp"

namespace btfz {

// BT.601 analog RGB <-> YUV with the constants of the reference implementation.
inline void rgb_to_yuv(const float rgb[3], float yuv[3]) {
    const float r = rgb[0], g = rgb[1], b = rgb[2];
    yuv[0] = 0.299f * r + 0.587f * g + 0.114f * b;
    yuv[1] = -0.14713f * r - 0.28886f * g + 0.436f * b;
    yuv[2] = 0.615f * r - 0.51499f * g - 0.10001f * b;
}
inline void yuv_to_rgb(const float yuv[3], float rgb[3]) {
    const float y = yuv[0], u = yuv[1], v = yuv[2];
    rgb[0] = y + 1.13983f * v;
    rgb[1] = y - 0.39465f * u - 0.58060f * v;
    rgb[2] = y + 2.03211f * u;
}

// Channel value (normalised space) -> pre-normalisation value (log YUV space) at pair j.
inline float denormalize(const Preprocess& pre, uint32_t j, float c) {
    return pre.normalize ? pre.mean[j] + pre.stddev[j] * c : c;
}
inline float normalize(const Preprocess& pre, uint32_t j, float c) {
    return pre.normalize ? (c - pre.mean[j]) / pre.stddev[j] : c;
}

// Log-YUV (already denormalised) -> linear RGB: undo the colour transform, then the log.
inline void log_channels_to_rgb(const Preprocess& pre, const float c[3], float rgb[3]) {
    if (pre.yuv && pre.ratio_chroma) {
        // c = (f(Y), U / d, V / d), d = Y + e, f = ln d with log, else Y.
        const float d = pre.log ? std::exp(c[0]) : c[0] + pre.log_epsilon;
        const float yuv[3] = {d - pre.log_epsilon, c[1] * d, c[2] * d};
        yuv_to_rgb(yuv, rgb);
        return;
    }
    if (pre.yuv) {
        yuv_to_rgb(c, rgb);
    } else {
        rgb[0] = c[0]; rgb[1] = c[1]; rgb[2] = c[2];
    }
    if (pre.log)
        for (int i = 0; i < 3; ++i) rgb[i] = std::exp(rgb[i]) - pre.log_epsilon;
}
// Linear RGB -> log-YUV (before normalisation).
inline void rgb_to_log_channels(const Preprocess& pre, const float rgb[3], float c[3]) {
    if (pre.yuv && pre.ratio_chroma) {
        float yuv[3];
        rgb_to_yuv(rgb, yuv);
        const float d = yuv[0] + pre.log_epsilon;
        c[0] = pre.log ? std::log(d) : yuv[0];
        c[1] = yuv[1] / d;
        c[2] = yuv[2] / d;
        return;
    }
    float t[3] = {rgb[0], rgb[1], rgb[2]};
    if (pre.log)
        for (int i = 0; i < 3; ++i) t[i] = std::log(t[i] + pre.log_epsilon);
    if (pre.yuv) {
        rgb_to_yuv(t, c);
    } else {
        c[0] = t[0]; c[1] = t[1]; c[2] = t[2];
    }
}

// d rgb_k / d c_i at linear RGB `rgb`, the channels c before normalisation (spec 8.2, 6.11):
// J[k][i], k = R, G, B. Plain: (rgb_k + e) M_ki with the log (negative rgb counted as 0), else
// M_ki (M = YUV -> RGB, or I without YUV). Ratio chroma, with d = Y + e, u = U / d, v = V / d:
// rgb_k = Y + d (u M_k1 + v M_k2), so J[k][0] = 1 + u M_k1 + v M_k2 (times d with the log) and
// J[k][i] = d M_ki for i = 1, 2.
inline void channel_jacobian(const Preprocess& pre, const float rgb[3], double J[3][3]) {
    constexpr double M[3][3] = {{1, 0, 1.13983}, {1, -0.39465, -0.58060}, {1, 2.03211, 0}};
    if (pre.yuv && pre.ratio_chroma) {
        float yuv[3];
        rgb_to_yuv(rgb, yuv);
        const double d = double(yuv[0]) + pre.log_epsilon, u = yuv[1] / d, v = yuv[2] / d;
        for (int k = 0; k < 3; ++k) {
            J[k][0] = (1 + u * M[k][1] + v * M[k][2]) * (pre.log ? d : 1.0);
            J[k][1] = d * M[k][1];
            J[k][2] = d * M[k][2];
        }
        return;
    }
    for (int k = 0; k < 3; ++k) {
        const double g = pre.log ? std::max(double(rgb[k]), 0.0) + pre.log_epsilon : 1.0;
        for (int i = 0; i < 3; ++i) J[k][i] = g * (pre.yuv ? M[k][i] : double(k == i));
    }
}

}  // namespace btfz
