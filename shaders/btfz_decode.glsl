// btfz_decode.glsl: evaluate a .btfz material in any GLSL shader (compute, fragment, ...).
//
// Requirements (the include checks what it can):
//   - GLSL 4.50 (Vulkan or OpenGL) or GLSL ES 3.10; 32-bit storage buffers only, no extension for
//     fp16 or 8-bit types (fp16 is read through unpackHalf2x16);
//   - the including shader enables `#extension GL_GOOGLE_include_directive : require` (glslang,
//     shaderc) and puts this folder on the include path: this file includes "btfz_gpu_layout.h",
//     the word layout shared with C (spec section 8.4);
//   - GLSL ES: default precision `highp` for float and int (compute shaders have it; a fragment
//     shader must declare `precision highp float; precision highp int;` before the include);
//   - the material: the words of btfz_get_gpu_words() (btfz.h) or btfz::pack_gpu_material()
//     (gpu_layout.hpp) in one storage buffer. Either
//       #define BTFZ_WORD(i) myBuffer.words[i]     (read from a buffer you declare), or
//       #define BTFZ_BINDING 3                     (this file declares `readonly buffer BtfzMaterial`
//       #define BTFZ_SET 0                          at that binding, std430; BTFZ_SET only for
//                                                   Vulkan; defaults 0 and 0)
//     before the include.
//
// Functions:
//   float btfz_value(uint slot, uint x, uint y, uint l, uint v)   normalised channel value, sampled
//   vec3  btfz_rgb_sampled(uint x, uint y, uint l, uint v)        linear RGB at sampled directions
//   vec3  btfz_rgb(uint x, uint y, vec3 light, vec3 view)         linear RGB at any directions (Eq. 1)
//   float btfz_log_sampled(slot, x, y, l, v), btfz_log(slot, x, y, light, view)
//                                      one channel, denormalised log space; vec3 btfz_to_rgb(vec3)
// Software rasterisers may cap the loop iterations of one invocation (lavapipe: 65535 in all,
// measured); there, evaluate one channel per invocation with btfz_log* and combine with btfz_to_rgb.
// Directions are unit vectors in the material's tangent frame (z = normal). Texel (x, y) must be
// inside the image; slot 0/1/2 = Y/U/V (or R/G/B). An absent channel counts as 0 in log space.
#ifndef BTFZ_DECODE_GLSL
#define BTFZ_DECODE_GLSL

#if !defined(GL_ES) && __VERSION__ < 450
#error "btfz_decode.glsl needs GLSL 4.50 (or GLSL ES 3.10)"
#endif
#if defined(GL_ES) && __VERSION__ < 310
#error "btfz_decode.glsl needs GLSL ES 3.10 (storage buffers)"
#endif

#include "btfz_gpu_layout.h"

#ifndef BTFZ_WORD
#ifndef BTFZ_SET
#define BTFZ_SET 0
#endif
#ifndef BTFZ_BINDING
#define BTFZ_BINDING 0
#endif
// ES fragment shaders default int to mediump: the words need all 32 bits.
#ifdef GL_ES
#define BTFZ_HIGHP highp
#else
#define BTFZ_HIGHP
#endif
#ifdef VULKAN
layout(std430, set = BTFZ_SET, binding = BTFZ_BINDING) readonly buffer BtfzMaterial { BTFZ_HIGHP uint btfz_words[]; };
#else
layout(std430, binding = BTFZ_BINDING) readonly buffer BtfzMaterial { BTFZ_HIGHP uint btfz_words[]; };
#endif
#define BTFZ_WORD(i) btfz_words[i]
#endif

// Locals are not `const`: GLSL ES allows const only with constant initialisers.
float btfz_half(uint word_base, uint i) {
    vec2 h = unpackHalf2x16(BTFZ_WORD(word_base + (i >> 1)));
    return (i & 1u) == 0u ? h.x : h.y;
}
uint btfz_byte(uint word_base, uint i) { return (BTFZ_WORD(word_base + (i >> 2)) >> (8u * (i & 3u))) & 255u; }
// The u24 location i (spec 6.6): bytes 3i..3i+2 of the packed stream, from at most two words.
uint btfz_location(uint word_base, uint i) {
    uint b = 3u * i;
    uint w = word_base + (b >> 2), sh = 8u * (b & 3u);
    uint lo = BTFZ_WORD(w) >> sh;
    return (sh <= 8u ? lo : lo | (BTFZ_WORD(w + 1u) << (32u - sh))) & 0xFFFFFFu;
}
// q = n / d and r = n % d for n < 2^24, d >= 1, through the reciprocal inv = 1 / d: the float
// quotient is off by a few units at most (inv need not be correctly rounded), a second pass on the
// remainder removes that, a last step the rounding of floor. Integer division costs far more than
// a coefficient's arithmetic on most GPUs and on software rasterisers.
uint btfz_divmod(uint n, uint d, float inv, out uint r) {
    uint q = uint(float(n) * inv);
    int rr = int(n) - int(q * d);
    int dq = int(floor(float(rr) * inv));
    q = uint(int(q) + dq);
    rr -= dq * int(d);
    if (rr < 0) { q -= 1u; rr += int(d); }
    else if (rr >= int(d)) { q += 1u; rr -= int(d); }
    r = uint(rr);
    return q;
}
float btfz_f(uint i) { return uintBitsToFloat(BTFZ_WORD(i)); }
bool btfz_has(uint slot) { return BTFZ_WORD(BTFZ_GPU_CHANNEL_BASE + BTFZ_GPU_CHANNEL_STRIDE * slot + BTFZ_GPU_CH_PRESENT) != 0u; }

// Where the coefficients of texel (x, y)'s patch in one channel slot live (spec 8.4), and the
// constants their loop needs.
// A joint channel (rank > 0, spec 6.9): o3 is the offset of J(k), A x rank, A = nL nV; o4 unused.
struct BtfzPatch {
    uint dict, o1, o2, o3, o4;  // half-element offsets of dictionary k's matrices (DICT / DICJ order)
    uint first, last, locs, vals;
    uint m1, m2, nL, nV, i1, i2;
    uint rank, A;
    float inv1, inv2, invL;
};
BtfzPatch btfz_patch(uint slot, uint x, uint y) {
    BtfzPatch p;
    uint ch = BTFZ_GPU_CHANNEL_BASE + BTFZ_GPU_CHANNEL_STRIDE * slot;
    p.m1 = BTFZ_WORD(BTFZ_GPU_M1);
    p.m2 = BTFZ_WORD(BTFZ_GPU_M2);
    p.nL = BTFZ_WORD(BTFZ_GPU_NL);
    p.nV = BTFZ_WORD(BTFZ_GPU_NV);
    uint K = BTFZ_WORD(BTFZ_GPU_K);
    uint pt = x / p.m1 + BTFZ_WORD(BTFZ_GPU_PATCHES_X) * (y / p.m2);
    p.i1 = x % p.m1;
    p.i2 = y % p.m2;
    uint k = btfz_byte(BTFZ_WORD(ch + BTFZ_GPU_CH_MEMBERSHIP), pt);
    p.dict = BTFZ_WORD(ch + BTFZ_GPU_CH_DICT);
    p.o1 = k * p.m1 * p.m1;
    p.o2 = K * p.m1 * p.m1 + k * p.m2 * p.m2;
    p.rank = BTFZ_WORD(ch + BTFZ_GPU_CH_JOINT_RANK);
    p.A = p.nL * p.nV;
    if (p.rank != 0u) {
        p.o3 = K * (p.m1 * p.m1 + p.m2 * p.m2) + k * p.A * p.rank;
        p.o4 = 0u;
    } else {
        p.o3 = K * (p.m1 * p.m1 + p.m2 * p.m2) + k * p.nL * p.nL;
        p.o4 = K * (p.m1 * p.m1 + p.m2 * p.m2 + p.nL * p.nL) + k * p.nV * p.nV;
    }
    p.first = BTFZ_WORD(BTFZ_WORD(ch + BTFZ_GPU_CH_OFFSETS) + pt);
    p.last = BTFZ_WORD(BTFZ_WORD(ch + BTFZ_GPU_CH_OFFSETS) + pt + 1u);
    p.locs = BTFZ_WORD(ch + BTFZ_GPU_CH_LOCATIONS);
    p.vals = BTFZ_WORD(ch + BTFZ_GPU_CH_VALUES);
    p.inv1 = 1.0 / float(p.m1);
    p.inv2 = 1.0 / float(p.m2);
    p.invL = 1.0 / float(p.nL);
    return p;
}

// A joint channel: sum of s * U1[i1,l1] * U2[i2,l2] * sum_{a,b} wl[a] wv[b] sc[a][b] J[l_a + nL v_b, l3]
// (spec 6.9, location l1 + m1 (l2 + m2 l3)).
float btfz_eval_joint(BtfzPatch p, uvec2 ls, vec2 wl, uvec2 vs, vec2 wv, mat2 sc) {
    float sum = 0.0;
    // Column l3 of J(k) starts at o3 + l3 A; rows j = l + nL v of the four pairs.
    uint j00 = ls.x + p.nL * vs.x, j01 = ls.x + p.nL * vs.y, j10 = ls.y + p.nL * vs.x, j11 = ls.y + p.nL * vs.y;
    vec4 w = vec4(wl.x * wv.x * sc[0][0], wl.x * wv.y * sc[0][1], wl.y * wv.x * sc[1][0], wl.y * wv.y * sc[1][1]);
    for (uint q = p.first; q < p.last; ++q) {
        uint l1, l2;
        uint loc = btfz_divmod(btfz_location(p.locs, q), p.m1, p.inv1, l1);
        uint l3 = btfz_divmod(loc, p.m2, p.inv2, l2);
        float u12 = btfz_half(p.dict, p.o1 + l1 * p.m1 + p.i1) * btfz_half(p.dict, p.o2 + l2 * p.m2 + p.i2);
        uint c3 = p.o3 + l3 * p.A;
        float ang = w.x * btfz_half(p.dict, c3 + j00) + w.y * btfz_half(p.dict, c3 + j01) +
                    w.z * btfz_half(p.dict, c3 + j10) + w.w * btfz_half(p.dict, c3 + j11);
        sum += btfz_half(p.vals, q) * u12 * ang;
    }
    return sum;
}

// Coefficient-space evaluation of one channel: sum over the patch's coefficients of
// s * U1[i1,l1] * U2[i2,l2] * sum_{a,b} wl[a] wv[b] sc[a][b] U3[l_a,l3] U4[v_b,l4] (spec 8.1 with
// two lights and two views: Eq. 1 of the SparseBTF supplement, spec 8.3); joint channels through
// btfz_eval_joint above.
float btfz_eval(uint slot, uint x, uint y, uvec2 ls, vec2 wl, uvec2 vs, vec2 wv, mat2 sc) {
    BtfzPatch p = btfz_patch(slot, x, y);
    if (p.rank != 0u) return btfz_eval_joint(p, ls, wl, vs, wv, sc);
    float sum = 0.0;
    for (uint q = p.first; q < p.last; ++q) {
        uint l1, l2, l3;
        uint loc = btfz_divmod(btfz_location(p.locs, q), p.m1, p.inv1, l1);
        loc = btfz_divmod(loc, p.m2, p.inv2, l2);
        uint l4 = btfz_divmod(loc, p.nL, p.invL, l3);
        float u12 = btfz_half(p.dict, p.o1 + l1 * p.m1 + p.i1) * btfz_half(p.dict, p.o2 + l2 * p.m2 + p.i2);
        uint r3 = p.o3 + l3 * p.nL, r4 = p.o4 + l4 * p.nV;
        float a0 = btfz_half(p.dict, r3 + ls.x), a1 = btfz_half(p.dict, r3 + ls.y);
        float b0 = btfz_half(p.dict, r4 + vs.x), b1 = btfz_half(p.dict, r4 + vs.y);
        float ang = wl.x * (wv.x * sc[0][0] * a0 * b0 + wv.y * sc[0][1] * a0 * b1) +
                    wl.y * (wv.x * sc[1][0] * a1 * b0 + wv.y * sc[1][1] * a1 * b1);
        sum += btfz_half(p.vals, q) * u12 * ang;
    }
    return sum;
}

// The plain texel value at sampled (l, v) (spec 8.1): one tap, so a loop of its own.
float btfz_value(uint slot, uint x, uint y, uint l, uint v) {
    BtfzPatch p = btfz_patch(slot, x, y);
    float sum = 0.0;
    if (p.rank != 0u) {
        // Joint channel (spec 6.9): three lookups per coefficient, J[l + nL v, l3].
        uint j = p.o3 + l + p.nL * v;
        for (uint q = p.first; q < p.last; ++q) {
            uint l1, l2;
            uint loc = btfz_divmod(btfz_location(p.locs, q), p.m1, p.inv1, l1);
            uint l3 = btfz_divmod(loc, p.m2, p.inv2, l2);
            sum += btfz_half(p.vals, q) * btfz_half(p.dict, p.o1 + l1 * p.m1 + p.i1) *
                   btfz_half(p.dict, p.o2 + l2 * p.m2 + p.i2) * btfz_half(p.dict, j + l3 * p.A);
        }
        return sum;
    }
    for (uint q = p.first; q < p.last; ++q) {
        uint l1, l2, l3;
        uint loc = btfz_divmod(btfz_location(p.locs, q), p.m1, p.inv1, l1);
        loc = btfz_divmod(loc, p.m2, p.inv2, l2);
        uint l4 = btfz_divmod(loc, p.nL, p.invL, l3);
        sum += btfz_half(p.vals, q) * btfz_half(p.dict, p.o1 + l1 * p.m1 + p.i1) * btfz_half(p.dict, p.o2 + l2 * p.m2 + p.i2) *
               btfz_half(p.dict, p.o3 + l3 * p.nL + l) * btfz_half(p.dict, p.o4 + l4 * p.nV + v);
    }
    return sum;
}

// Log-space channels -> linear RGB (undo YUV, then the log), spec section 8.2; with ratio chroma
// (spec 6.11) c = (f(Y), U / d, V / d), d = Y + e, f = ln d with log, else Y.
vec3 btfz_to_rgb(vec3 c) {
    uint flags = BTFZ_WORD(BTFZ_GPU_FLAGS);
    if ((flags & BTFZ_GPU_FLAG_RATIO) != 0u) {
        float e = btfz_f(BTFZ_GPU_LOG_EPSILON);
        float d = (flags & BTFZ_GPU_FLAG_LOG) != 0u ? exp(c.x) : c.x + e;
        vec3 yuv = vec3(d - e, c.y * d, c.z * d);
        return vec3(yuv.x + 1.13983 * yuv.z, yuv.x - 0.39465 * yuv.y - 0.58060 * yuv.z, yuv.x + 2.03211 * yuv.y);
    }
    vec3 rgb = c;
    if ((flags & BTFZ_GPU_FLAG_YUV) != 0u)
        rgb = vec3(c.x + 1.13983 * c.z, c.x - 0.39465 * c.y - 0.58060 * c.z, c.x + 2.03211 * c.y);
    if ((flags & BTFZ_GPU_FLAG_LOG) != 0u) rgb = exp(rgb) - vec3(btfz_f(BTFZ_GPU_LOG_EPSILON));
    return rgb;
}

// Denormalised log-space value of one channel at sampled (l, v); 0 for an absent channel.
float btfz_log_sampled(uint slot, uint x, uint y, uint l, uint v) {
    if (!btfz_has(slot)) return 0.0;
    uint j = l + BTFZ_WORD(BTFZ_GPU_NL) * v;
    return btfz_f(BTFZ_WORD(BTFZ_GPU_MEAN) + j) + btfz_f(BTFZ_WORD(BTFZ_GPU_STD) + j) * btfz_value(slot, x, y, l, v);
}

vec3 btfz_rgb_sampled(uint x, uint y, uint l, uint v) {
    return btfz_to_rgb(vec3(btfz_log_sampled(0u, x, y, l, v), btfz_log_sampled(1u, x, y, l, v),
                            btfz_log_sampled(2u, x, y, l, v)));
}

// Two nearest sampled directions (largest dot product, ties to the lower index) and their
// weights w0 = a1 / (a0 + a1), w1 = a0 / (a0 + a1) from the angles a0 <= a1, a = atan2(|d x t|, d.t) (spec "Angular
// interpolation"); one direction, or a0 + a1 == 0, gives weights (1, 0).
void btfz_nearest_two(uint table, uint n, vec3 d, out uvec2 idx, out vec2 w) {
    float b0 = -2.0, b1 = -2.0;
    vec3 t0 = vec3(0, 0, 1), t1 = vec3(0, 0, 1);
    idx = uvec2(0u);
    for (uint i = 0u; i < n; ++i) {
        vec3 t = vec3(btfz_f(table + 3u * i), btfz_f(table + 3u * i + 1u), btfz_f(table + 3u * i + 2u));
        float dt = dot(d, t);
        if (dt > b0) { b1 = b0; idx.y = idx.x; t1 = t0; b0 = dt; idx.x = i; t0 = t; }
        else if (dt > b1) { b1 = dt; idx.y = i; t1 = t; }
    }
    if (n < 2u) { idx.y = idx.x; w = vec2(1.0, 0.0); return; }
    // atan2(|d x t|, d . t): accurate near 0, where acos(dot) is not.
    float a0 = atan(length(cross(d, t0)), b0), a1 = atan(length(cross(d, t1)), b1);
    w = (a0 + a1 <= 0.0) ? vec2(1.0, 0.0) : vec2(a1, a0) / (a0 + a1);
}

// Denormalised log-space value of one channel at any directions (Eq. 1); 0 for an absent channel.
float btfz_log(uint slot, uint x, uint y, vec3 light, vec3 view) {
    if (!btfz_has(slot)) return 0.0;
    uint nL = BTFZ_WORD(BTFZ_GPU_NL), nV = BTFZ_WORD(BTFZ_GPU_NV);
    uvec2 ls, vs;
    vec2 wl, wv;
    btfz_nearest_two(BTFZ_WORD(BTFZ_GPU_LIGHTS), nL, light, ls, wl);
    btfz_nearest_two(BTFZ_WORD(BTFZ_GPU_VIEWS), nV, view, vs, wv);
    // Interpolation acts on denormalised log values: mean_j + std_j * value_j per sample pair.
    mat2 sc, mn;
    for (uint a = 0u; a < 2u; ++a)
        for (uint b = 0u; b < 2u; ++b) {
            uint j = ls[a] + nL * vs[b];
            sc[a][b] = btfz_f(BTFZ_WORD(BTFZ_GPU_STD) + j);
            mn[a][b] = btfz_f(BTFZ_WORD(BTFZ_GPU_MEAN) + j);
        }
    float mean = wl.x * (wv.x * mn[0][0] + wv.y * mn[0][1]) + wl.y * (wv.x * mn[1][0] + wv.y * mn[1][1]);
    return mean + btfz_eval(slot, x, y, ls, wl, vs, wv, sc);
}

vec3 btfz_rgb(uint x, uint y, vec3 light, vec3 view) {
    return btfz_to_rgb(vec3(btfz_log(0u, x, y, light, view), btfz_log(1u, x, y, light, view),
                            btfz_log(2u, x, y, light, view)));
}

#endif
