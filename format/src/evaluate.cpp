// Texel reconstruction X[i1,i2,l,v] = sum_z s_z U1[i1,l1] U2[i2,l2] U3[l,l3] U4[v,l4] (spec
// section 8.1; a joint angular channel, spec 6.9: sum_z s_z U1[i1,l1] U2[i2,l2] J[l + nL v, l3])
// and the nearest-two angular interpolation of SparseBTF supplement Eq. 1 (spec 8.3).
#include "btfz/evaluate.hpp"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

// No fused multiply-adds anywhere in this file: every product and sum rounds on its own, so the
// scalar, AVX2 and AVX-512 loops (whose targets allow FMA) give the same floats.
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define BTFZ_EVAL_X86 1
#endif

#include "btfz/colour.hpp"
#include "btfz/half.hpp"
#include "btfz/interp.hpp"

namespace btfz {

bool terms_fit(const Shape& s, uint32_t joint_rank) {
    return uint64_t(s.m1) * s.m1 <= 65536 && uint64_t(s.m2) * s.m2 <= 65536 &&
           (joint_rank ? joint_rank <= 65536 : s.nL <= 65536 && s.nV <= 65536);
}

void decode_terms(const Shape& s, const uint32_t* locations, const uint16_t* values, size_t count, Term* out,
                  uint32_t joint_rank) {
    for (size_t q = 0; q < count; ++q) {
        uint32_t idx = locations[q];  // i1 + m1 (i2 + m2 (l + nL v)), joint: i1 + m1 (i2 + m2 l3)
        const uint32_t l1 = idx % s.m1; idx /= s.m1;
        const uint32_t l2 = idx % s.m2; idx /= s.m2;
        out[q].s = half_to_float(values[q]);
        out[q].o1 = uint16_t(l1 * s.m1);
        out[q].o2 = uint16_t(l2 * s.m2);
        out[q].l3 = uint16_t(joint_rank ? idx : idx % s.nL);
        out[q].l4 = uint16_t(joint_rank ? 0 : idx / s.nL);
    }
}

namespace {

// Term sources for the loops below: each gives, for coefficient q of a patch, its value s and the
// offsets o1 = l1 m1, o2 = l2 m2 and the indices l3, l4 (joint: l3 the atom, l4 unused).
struct AosTerms {  // decoded Term records (streaming tiles)
    const Term* t;
    float s(uint32_t q) const { return t[q].s; }
    uint32_t o1(uint32_t q) const { return t[q].o1; }
    uint32_t o2(uint32_t q) const { return t[q].o2; }
    uint32_t l3(uint32_t q) const { return t[q].l3; }
    uint32_t l4(uint32_t q) const { return t[q].l4; }
};
struct SoaTerms {  // decoded terms as arrays (whole materials), what the 8-wide loops read: the
    // first two "offsets" are l1, l2 (V1, V2 then point at the texel's rows of the transposed U1, U2)
    const float* sv;
    const uint16_t *o1v, *o2v, *l3v, *l4v;
    float s(uint32_t q) const { return sv[q]; }
    uint32_t o1(uint32_t q) const { return o1v[q]; }
    uint32_t o2(uint32_t q) const { return o2v[q]; }
    uint32_t l3(uint32_t q) const { return l3v[q]; }
    uint32_t l4(uint32_t q) const { return l4v[q]; }
};
// Locations decoded per term (spec 6.6; shapes whose indices do not fit Term): the divisions as
// multiplications by 1/d in double (Divider in evaluate.hpp: exact for n, d < 2^24).
struct LocTerms {
    const uint32_t* loc;
    const uint16_t* val;
    double inv1, inv2, inv3;  // 1/m1, 1/m2, 1/nL (joint: 1/1)
    uint32_t m1, m2, n3;
    bool joint;
    static uint32_t quot(uint32_t n, double inv) { return uint32_t((double(n) + 0.5) * inv); }
    float s(uint32_t q) const { return half_to_float(val[q]); }
    uint32_t o1(uint32_t q) const { const uint32_t i = loc[q]; return (i - quot(i, inv1) * m1) * m1; }
    uint32_t o2(uint32_t q) const { const uint32_t r = quot(loc[q], inv1); return (r - quot(r, inv2) * m2) * m2; }
    uint32_t rest(uint32_t q) const { return quot(quot(loc[q], inv1), inv2); }
    uint32_t l3(uint32_t q) const { const uint32_t r = rest(q); return joint ? r : r - quot(r, inv3) * n3; }
    uint32_t l4(uint32_t q) const { return joint ? 0 : quot(rest(q), inv3); }
};

// The term loops. Every sum over a patch's n terms is formed in one fixed order, on every path
// (scalar, 8-wide, decoded terms or locations): lane j (0..7) sums terms j, j + 8, ... of the first
// 8 floor(n / 8); the lanes are added as ((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7)); the
// remaining terms are summed in order from 0 and added last. The 8-wide loops (AVX2 gathers, no FMA:
// each product rounds as the scalar one) therefore give the scalar loops' floats bit for bit, on any
// CPU. Terms: s V1[o1] V2[o2] A[l3] B[l4] (separable; V1 = U(1,k) + i1, V2 = U(2,k) + i2, A = U(3,k)
// row l, B = U(4,k) row v) or s V1[o1] V2[o2] J[l3] (joint; J the query's row of J(k)), the products
// formed left to right. The four-tap forms share b = s V1[o1] V2[o2] (and a = b A[l3]): the same
// products, so each tap equals the one-tap sum.
inline float reduce8(const float a[8]) {
    const float h0 = a[0] + a[4], h1 = a[1] + a[5], h2 = a[2] + a[6], h3 = a[3] + a[7];
    return (h0 + h2) + (h1 + h3);
}
// Terms [from, n) in order (the remainder of the lanes); f(q, p) writes term q's N products.
template <int N, class F>
void tail(uint32_t from, uint32_t n, const F& f, float out[N]) {
    for (int i = 0; i < N; ++i) out[i] = 0;
    float p[N];
    for (uint32_t q = from; q < n; ++q) {
        f(q, p);
        for (int i = 0; i < N; ++i) out[i] += p[i];
    }
}
template <int N, class F>
void lanes_scalar(uint32_t n, const F& f, float out[N]) {
    float acc[N][8] = {};
    float p[N];
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8)
        for (int j = 0; j < 8; ++j) {
            f(q + j, p);
            for (int i = 0; i < N; ++i) acc[i][j] += p[i];
        }
    tail<N>(q, n, f, out);
    if (q)
        for (int i = 0; i < N; ++i) out[i] = reduce8(acc[i]) + out[i];
}
template <class T>
struct Sep1 {  // one tap, separable
    const T& t;
    const float *V1, *V2, *A, *B;
    void operator()(uint32_t q, float p[1]) const { p[0] = t.s(q) * V1[t.o1(q)] * V2[t.o2(q)] * A[t.l3(q)] * B[t.l4(q)]; }
};
template <class T>
struct Sep4 {  // taps (l0, v0), (l0, v1), (l1, v0), (l1, v1)
    const T& t;
    const float *V1, *V2, *A0, *A1, *B0, *B1;
    void operator()(uint32_t q, float p[4]) const {
        const uint32_t l3 = t.l3(q), l4 = t.l4(q);
        const float b = t.s(q) * V1[t.o1(q)] * V2[t.o2(q)];
        const float a0 = b * A0[l3], a1 = b * A1[l3];
        p[0] = a0 * B0[l4];
        p[1] = a0 * B1[l4];
        p[2] = a1 * B0[l4];
        p[3] = a1 * B1[l4];
    }
};
template <class T>
struct Joint1 {
    const T& t;
    const float *V1, *V2, *J;
    void operator()(uint32_t q, float p[1]) const { p[0] = t.s(q) * V1[t.o1(q)] * V2[t.o2(q)] * J[t.l3(q)]; }
};
template <class T>
struct Joint4 {
    const T& t;
    const float *V1, *V2;
    const float* const* J;  // 4 rows
    void operator()(uint32_t q, float p[4]) const {
        const uint32_t l3 = t.l3(q);
        const float b = t.s(q) * V1[t.o1(q)] * V2[t.o2(q)];
        for (int i = 0; i < 4; ++i) p[i] = b * J[i][l3];
    }
};

#ifdef BTFZ_EVAL_X86
#define BTFZ_AVX2 __attribute__((target("avx2")))
BTFZ_AVX2 inline __m256i idx8(const uint16_t* p) {
    return _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}
BTFZ_AVX2 inline float lanes(__m256 a) {  // reduce8's order
    const __m128 h = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));  // h_j = a_j + a_(j+4)
    const __m128 g = _mm_add_ps(h, _mm_movehl_ps(h, h));                                   // h0 + h2, h1 + h3
    return _mm_cvtss_f32(_mm_add_ss(g, _mm_shuffle_ps(g, g, 1)));
}
BTFZ_AVX2 void sep1_avx2(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* A, const float* B,
                         float out[1]) {
    __m256 acc = _mm256_setzero_ps();
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 x = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_i32gather_ps(V1, idx8(t.o1v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(V2, idx8(t.o2v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(A, idx8(t.l3v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(B, idx8(t.l4v + q), 4));
        acc = _mm256_add_ps(acc, x);
    }
    const float a = lanes(acc);
    _mm256_zeroupper();  // the remainder is SSE code: no AVX-SSE transition penalty
    tail<1>(q, n, Sep1<SoaTerms>{t, V1, V2, A, B}, out);
    if (q) out[0] = a + out[0];
}
BTFZ_AVX2 void sep4_avx2(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* A0, const float* A1,
                         const float* B0, const float* B1, float out[4]) {
    __m256 c00 = _mm256_setzero_ps(), c01 = c00, c10 = c00, c11 = c00;
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 b = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_i32gather_ps(V1, idx8(t.o1v + q), 4));
        b = _mm256_mul_ps(b, _mm256_i32gather_ps(V2, idx8(t.o2v + q), 4));
        const __m256i i3 = idx8(t.l3v + q), i4 = idx8(t.l4v + q);
        const __m256 a0 = _mm256_mul_ps(b, _mm256_i32gather_ps(A0, i3, 4));
        const __m256 a1 = _mm256_mul_ps(b, _mm256_i32gather_ps(A1, i3, 4));
        const __m256 b0 = _mm256_i32gather_ps(B0, i4, 4), b1 = _mm256_i32gather_ps(B1, i4, 4);
        c00 = _mm256_add_ps(c00, _mm256_mul_ps(a0, b0));
        c01 = _mm256_add_ps(c01, _mm256_mul_ps(a0, b1));
        c10 = _mm256_add_ps(c10, _mm256_mul_ps(a1, b0));
        c11 = _mm256_add_ps(c11, _mm256_mul_ps(a1, b1));
    }
    const float a[4] = {lanes(c00), lanes(c01), lanes(c10), lanes(c11)};
    _mm256_zeroupper();
    tail<4>(q, n, Sep4<SoaTerms>{t, V1, V2, A0, A1, B0, B1}, out);
    if (q)
        for (int i = 0; i < 4; ++i) out[i] = a[i] + out[i];
}
BTFZ_AVX2 void joint1_avx2(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* J, float out[1]) {
    __m256 acc = _mm256_setzero_ps();
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 x = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_i32gather_ps(V1, idx8(t.o1v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(V2, idx8(t.o2v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(J, idx8(t.l3v + q), 4));
        acc = _mm256_add_ps(acc, x);
    }
    const float a = lanes(acc);
    _mm256_zeroupper();
    tail<1>(q, n, Joint1<SoaTerms>{t, V1, V2, J}, out);
    if (q) out[0] = a + out[0];
}
BTFZ_AVX2 void joint4_avx2(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* const J[4], float out[4]) {
    __m256 c0 = _mm256_setzero_ps(), c1 = c0, c2 = c0, c3 = c0;
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 b = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_i32gather_ps(V1, idx8(t.o1v + q), 4));
        b = _mm256_mul_ps(b, _mm256_i32gather_ps(V2, idx8(t.o2v + q), 4));
        const __m256i i3 = idx8(t.l3v + q);
        c0 = _mm256_add_ps(c0, _mm256_mul_ps(b, _mm256_i32gather_ps(J[0], i3, 4)));
        c1 = _mm256_add_ps(c1, _mm256_mul_ps(b, _mm256_i32gather_ps(J[1], i3, 4)));
        c2 = _mm256_add_ps(c2, _mm256_mul_ps(b, _mm256_i32gather_ps(J[2], i3, 4)));
        c3 = _mm256_add_ps(c3, _mm256_mul_ps(b, _mm256_i32gather_ps(J[3], i3, 4)));
    }
    const float a[4] = {lanes(c0), lanes(c1), lanes(c2), lanes(c3)};
    _mm256_zeroupper();
    tail<4>(q, n, Joint4<SoaTerms>{t, V1, V2, J}, out);
    if (q)
        for (int i = 0; i < 4; ++i) out[i] = a[i] + out[i];
}
// With m1, m2 <= 16 (rows of 16 floats, t1_, t2_) and AVX-512 VL: the same loops with the U1, U2
// entries taken from two registers by a permute (16-entry table) instead of a gather from memory.
// The same products and additions: the same floats.
#define BTFZ_AVX512 __attribute__((target("avx2,avx512f,avx512vl")))
BTFZ_AVX512 void sep1_512(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* A, const float* B,
                         float out[1]) {
    const __m256 v1a = _mm256_loadu_ps(V1), v1b = _mm256_loadu_ps(V1 + 8), v2a = _mm256_loadu_ps(V2), v2b = _mm256_loadu_ps(V2 + 8);
    __m256 acc = _mm256_setzero_ps();
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 x = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_permutex2var_ps(v1a, idx8(t.o1v + q), v1b));
        x = _mm256_mul_ps(x, _mm256_permutex2var_ps(v2a, idx8(t.o2v + q), v2b));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(A, idx8(t.l3v + q), 4));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(B, idx8(t.l4v + q), 4));
        acc = _mm256_add_ps(acc, x);
    }
    const float a = lanes(acc);
    _mm256_zeroupper();  // the remainder is SSE code: no AVX-SSE transition penalty
    tail<1>(q, n, Sep1<SoaTerms>{t, V1, V2, A, B}, out);
    if (q) out[0] = a + out[0];
}
BTFZ_AVX512 void sep4_512(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* A0, const float* A1,
                         const float* B0, const float* B1, float out[4]) {
    const __m256 v1a = _mm256_loadu_ps(V1), v1b = _mm256_loadu_ps(V1 + 8), v2a = _mm256_loadu_ps(V2), v2b = _mm256_loadu_ps(V2 + 8);
    __m256 c00 = _mm256_setzero_ps(), c01 = c00, c10 = c00, c11 = c00;
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 b = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_permutex2var_ps(v1a, idx8(t.o1v + q), v1b));
        b = _mm256_mul_ps(b, _mm256_permutex2var_ps(v2a, idx8(t.o2v + q), v2b));
        const __m256i i3 = idx8(t.l3v + q), i4 = idx8(t.l4v + q);
        const __m256 a0 = _mm256_mul_ps(b, _mm256_i32gather_ps(A0, i3, 4));
        const __m256 a1 = _mm256_mul_ps(b, _mm256_i32gather_ps(A1, i3, 4));
        const __m256 b0 = _mm256_i32gather_ps(B0, i4, 4), b1 = _mm256_i32gather_ps(B1, i4, 4);
        c00 = _mm256_add_ps(c00, _mm256_mul_ps(a0, b0));
        c01 = _mm256_add_ps(c01, _mm256_mul_ps(a0, b1));
        c10 = _mm256_add_ps(c10, _mm256_mul_ps(a1, b0));
        c11 = _mm256_add_ps(c11, _mm256_mul_ps(a1, b1));
    }
    const float a[4] = {lanes(c00), lanes(c01), lanes(c10), lanes(c11)};
    _mm256_zeroupper();
    tail<4>(q, n, Sep4<SoaTerms>{t, V1, V2, A0, A1, B0, B1}, out);
    if (q)
        for (int i = 0; i < 4; ++i) out[i] = a[i] + out[i];
}
BTFZ_AVX512 void joint1_512(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* J, float out[1]) {
    const __m256 v1a = _mm256_loadu_ps(V1), v1b = _mm256_loadu_ps(V1 + 8), v2a = _mm256_loadu_ps(V2), v2b = _mm256_loadu_ps(V2 + 8);
    __m256 acc = _mm256_setzero_ps();
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 x = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_permutex2var_ps(v1a, idx8(t.o1v + q), v1b));
        x = _mm256_mul_ps(x, _mm256_permutex2var_ps(v2a, idx8(t.o2v + q), v2b));
        x = _mm256_mul_ps(x, _mm256_i32gather_ps(J, idx8(t.l3v + q), 4));
        acc = _mm256_add_ps(acc, x);
    }
    const float a = lanes(acc);
    _mm256_zeroupper();
    tail<1>(q, n, Joint1<SoaTerms>{t, V1, V2, J}, out);
    if (q) out[0] = a + out[0];
}
BTFZ_AVX512 void joint4_512(const SoaTerms& t, uint32_t n, const float* V1, const float* V2, const float* const J[4], float out[4]) {
    const __m256 v1a = _mm256_loadu_ps(V1), v1b = _mm256_loadu_ps(V1 + 8), v2a = _mm256_loadu_ps(V2), v2b = _mm256_loadu_ps(V2 + 8);
    __m256 c0 = _mm256_setzero_ps(), c1 = c0, c2 = c0, c3 = c0;
    uint32_t q = 0;
    for (; q + 8 <= n; q += 8) {
        __m256 b = _mm256_mul_ps(_mm256_loadu_ps(t.sv + q), _mm256_permutex2var_ps(v1a, idx8(t.o1v + q), v1b));
        b = _mm256_mul_ps(b, _mm256_permutex2var_ps(v2a, idx8(t.o2v + q), v2b));
        const __m256i i3 = idx8(t.l3v + q);
        c0 = _mm256_add_ps(c0, _mm256_mul_ps(b, _mm256_i32gather_ps(J[0], i3, 4)));
        c1 = _mm256_add_ps(c1, _mm256_mul_ps(b, _mm256_i32gather_ps(J[1], i3, 4)));
        c2 = _mm256_add_ps(c2, _mm256_mul_ps(b, _mm256_i32gather_ps(J[2], i3, 4)));
        c3 = _mm256_add_ps(c3, _mm256_mul_ps(b, _mm256_i32gather_ps(J[3], i3, 4)));
    }
    const float a[4] = {lanes(c0), lanes(c1), lanes(c2), lanes(c3)};
    _mm256_zeroupper();
    tail<4>(q, n, Joint4<SoaTerms>{t, V1, V2, J}, out);
    if (q)
        for (int i = 0; i < 4; ++i) out[i] = a[i] + out[i];
}
#endif

// pairs(): the last light and the last view searched on this thread, by evaluator and exact bits.
struct PairMemo {
    uint64_t owner = 0;
    uint32_t bits[2] = {0, 0};
    AngularPair pair;
};
thread_local PairMemo g_light_memo, g_view_memo;
std::atomic<uint64_t> g_evaluators{0};

AngularPair memo_nearest_two(PairMemo& memo, uint64_t owner, const std::vector<std::array<float, 3>>& table, Direction d) {
    uint32_t b[2];
    std::memcpy(&b[0], &d.theta, 4);
    std::memcpy(&b[1], &d.phi, 4);
    if (memo.owner != owner || memo.bits[0] != b[0] || memo.bits[1] != b[1]) {
        memo.pair = nearest_two(table, d);
        memo.owner = owner;
        memo.bits[0] = b[0];
        memo.bits[1] = b[1];
    }
    return memo.pair;
}

int cpu_simd() {
#if defined(BTFZ_EVAL_X86) && defined(__GNUC__)
    if (!__builtin_cpu_supports("avx2")) return 0;
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") ? 2 : 1;
#else
    return 0;
#endif
}

}  // namespace

Evaluator::Evaluator(const Material& m) : m_(m), first_(m.channels.size()) {
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const auto& counts = m.channels[c].counts;
        first_[c].assign(counts.size() + 1, 0);
        for (size_t p = 0; p < counts.size(); ++p) first_[c][p + 1] = first_[c][p] + counts[p];
    }
    init();
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        // Only well-formed channels (as every file the reader accepts); others keep the plain path.
        const uint32_t r = rank_[c];
        const uint64_t bound = r ? uint64_t(m.m1) * m.m2 * r : m.shape().size();
        bool ok = terms_fit(m.shape(), r) && ch.locations.size() == ch.values.size();
        for (uint32_t x : ch.locations) ok = ok && x < bound;
        TermArrays a;
        if (ok) {
            const size_t n = ch.locations.size();
            std::vector<Term> t(n);
            decode_terms(m.shape(), ch.locations.data(), ch.values.data(), n, t.data(), r);
            a.s.resize(n);
            a.l1.resize(n);
            a.l2.resize(n);
            a.l3.resize(n);
            a.l4.resize(n);
            for (size_t q = 0; q < n; ++q) {
                a.s[q] = t[q].s;
                a.l1[q] = uint16_t(t[q].o1 / m.m1);
                a.l2[q] = uint16_t(t[q].o2 / m.m2);
                a.l3[q] = t[q].l3;
                a.l4[q] = t[q].l4;
            }
        }
        terms_.push_back(std::move(a));
    }
}

Evaluator::Evaluator(const Material& m, PatchLookup lookup) : m_(m), lookup_(std::move(lookup)) { init(); }

void Evaluator::init() {
    id_ = ++g_evaluators;
    // BTFZ_EVAL_SIMD=0 or 1 caps the loops at scalar or AVX2 (the same floats; for comparisons and
    // measurements).
    simd_ = cpu_simd();
    if (const char* cap = std::getenv("BTFZ_EVAL_SIMD"))
        if (cap[0] >= '0' && cap[0] <= '2' && cap[1] == 0) simd_ = std::min(simd_, cap[0] - '0');
    w1_ = std::max<uint32_t>(16, m_.m1);
    w2_ = std::max<uint32_t>(16, m_.m2);
    for (const SparseChannel& ch : m_.channels) {
        const Ensemble& e = ch.ensemble;
        for (int j = 0; j < 2; ++j) {
            const uint64_t n = j ? m_.m2 : m_.m1, w = j ? w2_ : w1_;
            std::vector<float> a(size_t(e.K * n * w), 0.f);
            for (uint64_t k = 0; k < e.K && (k + 1) * n * n <= e.mode[j].size(); ++k)
                for (uint64_t i = 0; i < n; ++i)
                    for (uint64_t l = 0; l < n; ++l) a[(k * n + i) * w + l] = e.mode[j][k * n * n + l * n + i];
            (j ? t2_ : t1_).push_back(std::move(a));
        }
    }
    const char* names = m_.pre.yuv ? "YUV" : "RGB";
    for (size_t c = 0; c < m_.channels.size(); ++c)
        for (int k = 0; k < 3; ++k)
            if (m_.channels[c].name == names[k]) slot_[k] = int(c);
    div_m1_ = Divider(m_.m1);
    div_m2_ = Divider(m_.m2);
    div_nL_ = Divider(uint32_t(m_.lights.size()));
    patches_x_ = m_.patches_x();
    light_vec_ = direction_vectors(m_.lights);
    view_vec_ = direction_vectors(m_.views);
    const uint64_t nL = m_.lights.size(), nV = m_.views.size();
    for (const SparseChannel& ch : m_.channels) {
        const Ensemble& e = ch.ensemble;
        rank_.push_back(e.joint_rank);
        if (e.joint()) {
            // J(k)[j, a] = mode[2][k A r + a A + j] (model.hpp), stored as rows: a query's pair j is
            // r contiguous floats.
            const uint64_t A = nL * nV, r = e.joint_rank;
            std::vector<float> a(e.mode[2].size());
            for (uint64_t k = 0; k < e.K && (k + 1) * A * r <= a.size(); ++k)
                for (uint64_t at = 0; at < r; ++at)
                    for (uint64_t j = 0; j < A; ++j) a[(k * A + j) * r + at] = e.mode[2][(k * r + at) * A + j];
            t3_.push_back(std::move(a));
            t4_.emplace_back();
            continue;
        }
        std::vector<float> a(e.mode[2].size()), b(e.mode[3].size());
        for (uint64_t k = 0; k < e.K && (k + 1) * nL * nL <= a.size(); ++k)
            for (uint64_t r = 0; r < nL; ++r)
                for (uint64_t c = 0; c < nL; ++c) a[k * nL * nL + r * nL + c] = e.mode[2][k * nL * nL + c * nL + r];
        for (uint64_t k = 0; k < e.K && (k + 1) * nV * nV <= b.size(); ++k)
            for (uint64_t r = 0; r < nV; ++r)
                for (uint64_t c = 0; c < nV; ++c) b[k * nV * nV + r * nV + c] = e.mode[3][k * nV * nV + c * nV + r];
        t3_.push_back(std::move(a));
        t4_.push_back(std::move(b));
    }
}

PatchView Evaluator::view(size_t c, uint32_t p) const {
    PatchView pv;
    if (lookup_) {
        if (!lookup_(c, p, pv))
            throw NotResident(p, "btfz: patch " + std::to_string(p) + " (channel " + m_.channels[c].name +
                                     ") is not resident: load its tile first");
        return pv;
    }
    const SparseChannel& ch = m_.channels[c];
    const uint64_t q0 = first_[c][p];
    pv.k = ch.membership[p];
    pv.count = uint32_t(first_[c][p + 1] - q0);
    pv.locations = ch.locations.data() + q0;
    pv.values = ch.values.data() + q0;
    return pv;  // the decoded terms: terms_[c] from q0 (sum1, sum4)
}

bool Evaluator::resident(uint32_t patch) const {
    if (!lookup_) return patch < m_.patch_count();
    PatchView pv;
    for (size_t c = 0; c < m_.channels.size(); ++c)
        if (!lookup_(c, patch, pv)) return false;
    return true;
}

float Evaluator::sum1(size_t c, uint32_t p, uint32_t i1, uint32_t i2, uint32_t l, uint32_t v) const {
    const Ensemble& e = m_.channels[c].ensemble;
    const uint32_t m1 = m_.m1, m2 = m_.m2, nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    const PatchView pv = view(c, p);
    const uint32_t k = pv.k, n = pv.count, r = rank_[c];
    const float* V1 = &e.mode[0][size_t(k) * m1 * m1] + i1;
    const float* V2 = &e.mode[1][size_t(k) * m2 * m2] + i2;
    const float* W1 = t1_[c].data() + (size_t(k) * m1 + i1) * w1_;  // the same rows, contiguous (decoded terms)
    const float* W2 = t2_[c].data() + (size_t(k) * m2 + i2) * w2_;
    const bool perm = simd_ == 2 && w1_ == 16 && w2_ == 16;
    const TermArrays* ta = lookup_ || terms_[c].s.empty() ? nullptr : &terms_[c];
    const uint64_t q0 = ta ? first_[c][p] : 0;
    const SoaTerms st = ta ? SoaTerms{ta->s.data() + q0, ta->l1.data() + q0, ta->l2.data() + q0, ta->l3.data() + q0, ta->l4.data() + q0}
                           : SoaTerms{};
    const AosTerms at{pv.terms};
    const LocTerms lt{pv.locations, pv.values, div_m1_.inv, div_m2_.inv, r ? 1.0 : div_nL_.inv, m1, m2, r ? 1 : nL, r != 0};
    float o[1];
    if (r) {
        const uint64_t A = uint64_t(nL) * nV;
        const float* J = &t3_[c][(uint64_t(k) * A + l + uint64_t(nL) * v) * r];  // row j of J(k), r floats
        if (!ta && pv.terms) lanes_scalar<1>(n, Joint1<AosTerms>{at, V1, V2, J}, o);
        else if (!ta) lanes_scalar<1>(n, Joint1<LocTerms>{lt, V1, V2, J}, o);
#ifdef BTFZ_EVAL_X86
        else if (perm) joint1_512(st, n, W1, W2, J, o);
        else if (simd_) joint1_avx2(st, n, W1, W2, J, o);
#endif
        else lanes_scalar<1>(n, Joint1<SoaTerms>{st, W1, W2, J}, o);
        return o[0];
    }
    // Row l of U(3,k) and row v of U(4,k), contiguous (t3_, t4_).
    const float* U3l = &t3_[c][(size_t(k) * nL + l) * nL];
    const float* U4v = &t4_[c][(size_t(k) * nV + v) * nV];
    if (!ta && pv.terms) lanes_scalar<1>(n, Sep1<AosTerms>{at, V1, V2, U3l, U4v}, o);
    else if (!ta) lanes_scalar<1>(n, Sep1<LocTerms>{lt, V1, V2, U3l, U4v}, o);
#ifdef BTFZ_EVAL_X86
    else if (perm) sep1_512(st, n, W1, W2, U3l, U4v, o);
    else if (simd_) sep1_avx2(st, n, W1, W2, U3l, U4v, o);
#endif
    else lanes_scalar<1>(n, Sep1<SoaTerms>{st, W1, W2, U3l, U4v}, o);
    return o[0];
}

void Evaluator::sum4(size_t c, uint32_t p, uint32_t i1, uint32_t i2, const uint32_t l[2], const uint32_t v[2],
                     float out[2][2]) const {
    const Ensemble& e = m_.channels[c].ensemble;
    const uint32_t m1 = m_.m1, m2 = m_.m2, nL = uint32_t(m_.lights.size()), nV = uint32_t(m_.views.size());
    const PatchView pv = view(c, p);
    const uint32_t k = pv.k, n = pv.count, r = rank_[c];
    const float* V1 = &e.mode[0][size_t(k) * m1 * m1] + i1;
    const float* V2 = &e.mode[1][size_t(k) * m2 * m2] + i2;
    const float* W1 = t1_[c].data() + (size_t(k) * m1 + i1) * w1_;  // the same rows, contiguous (decoded terms)
    const float* W2 = t2_[c].data() + (size_t(k) * m2 + i2) * w2_;
    const bool perm = simd_ == 2 && w1_ == 16 && w2_ == 16;
    const TermArrays* ta = lookup_ || terms_[c].s.empty() ? nullptr : &terms_[c];
    const uint64_t q0 = ta ? first_[c][p] : 0;
    const SoaTerms st = ta ? SoaTerms{ta->s.data() + q0, ta->l1.data() + q0, ta->l2.data() + q0, ta->l3.data() + q0, ta->l4.data() + q0}
                           : SoaTerms{};
    const AosTerms at{pv.terms};
    const LocTerms lt{pv.locations, pv.values, div_m1_.inv, div_m2_.inv, r ? 1.0 : div_nL_.inv, m1, m2, r ? 1 : nL, r != 0};
    float o[4];
    if (r) {
        const uint64_t A = uint64_t(nL) * nV;
        const float* Jk = &t3_[c][uint64_t(k) * A * r];
        const float* const J[4] = {Jk + (l[0] + uint64_t(nL) * v[0]) * r, Jk + (l[0] + uint64_t(nL) * v[1]) * r,
                                   Jk + (l[1] + uint64_t(nL) * v[0]) * r, Jk + (l[1] + uint64_t(nL) * v[1]) * r};
        if (!ta && pv.terms) lanes_scalar<4>(n, Joint4<AosTerms>{at, V1, V2, J}, o);
        else if (!ta) lanes_scalar<4>(n, Joint4<LocTerms>{lt, V1, V2, J}, o);
#ifdef BTFZ_EVAL_X86
        else if (perm) joint4_512(st, n, W1, W2, J, o);
        else if (simd_) joint4_avx2(st, n, W1, W2, J, o);
#endif
        else lanes_scalar<4>(n, Joint4<SoaTerms>{st, W1, W2, J}, o);
    } else {
        const float* U3a = &t3_[c][(size_t(k) * nL + l[0]) * nL];
        const float* U3b = &t3_[c][(size_t(k) * nL + l[1]) * nL];
        const float* U4a = &t4_[c][(size_t(k) * nV + v[0]) * nV];
        const float* U4b = &t4_[c][(size_t(k) * nV + v[1]) * nV];
        if (!ta && pv.terms) lanes_scalar<4>(n, Sep4<AosTerms>{at, V1, V2, U3a, U3b, U4a, U4b}, o);
        else if (!ta) lanes_scalar<4>(n, Sep4<LocTerms>{lt, V1, V2, U3a, U3b, U4a, U4b}, o);
#ifdef BTFZ_EVAL_X86
        else if (perm) sep4_512(st, n, W1, W2, U3a, U3b, U4a, U4b, o);
        else if (simd_) sep4_avx2(st, n, W1, W2, U3a, U3b, U4a, U4b, o);
#endif
        else lanes_scalar<4>(n, Sep4<SoaTerms>{st, W1, W2, U3a, U3b, U4a, U4b}, o);
    }
    out[0][0] = o[0];
    out[0][1] = o[1];
    out[1][0] = o[2];
    out[1][1] = o[3];
}

float Evaluator::value(size_t c, uint32_t x, uint32_t y, uint32_t l, uint32_t v) const {
    m_.channels.at(c);
    if (x >= m_.width || y >= m_.height || l >= m_.lights.size() || v >= m_.views.size())
        throw std::out_of_range("btfz: texel or direction index");
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);
    return sum1(c, p, i1, i2, l, v);
}

bool Evaluator::has_rgb() const { return slot_[0] >= 0 && slot_[1] >= 0 && slot_[2] >= 0; }

void Evaluator::rgb(uint32_t x, uint32_t y, uint32_t l, uint32_t v, float out[3]) const {
    const uint32_t nL = uint32_t(m_.lights.size());
    if (x >= m_.width || y >= m_.height || l >= nL || v >= m_.views.size()) throw std::out_of_range("btfz: texel or direction index");
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);  // once for the three channels (they share the patch grid)
    float c[3];
    for (int k = 0; k < 3; ++k) c[k] = slot_[k] >= 0 ? denormalize(m_.pre, l + nL * v, sum1(size_t(slot_[k]), p, i1, i2, l, v)) : 0.f;
    log_channels_to_rgb(m_.pre, c, out);
}

void Evaluator::pairs(Direction light, Direction view, AngularPair& pl, AngularPair& pv) const {
    pl = memo_nearest_two(g_light_memo, id_, light_vec_, light);
    pv = memo_nearest_two(g_view_memo, id_, view_vec_, view);
}

float Evaluator::log_value_pairs(size_t c, uint32_t p, uint32_t i1, uint32_t i2, const AngularPair& pl, const AngularPair& pv) const {
    float X[2][2];
    sum4(c, p, i1, i2, pl.index, pv.index, X);
    float sum = 0;
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            const float w = pl.weight[a] * pv.weight[b];
            if (w != 0.f) sum += w * denormalize(m_.pre, pl.index[a] + uint32_t(m_.lights.size()) * pv.index[b], X[a][b]);
        }
    return sum;
}

float Evaluator::log_value_at(size_t c, uint32_t x, uint32_t y, Direction light, Direction view) const {
    m_.channels.at(c);
    if (x >= m_.width || y >= m_.height) throw std::out_of_range("btfz: texel index");
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);
    AngularPair pl, pv;
    pairs(light, view, pl, pv);
    return log_value_pairs(c, p, i1, i2, pl, pv);
}

void Evaluator::rgb_at(uint32_t x, uint32_t y, Direction light, Direction view, float out[3]) const {
    if (x >= m_.width || y >= m_.height) throw std::out_of_range("btfz: texel index");
    // The nearest two samples depend on the directions only: once for all channels; the patch too.
    AngularPair pl, pv;
    pairs(light, view, pl, pv);
    uint32_t p, i1, i2;
    locate(x, y, p, i1, i2);
    float c[3];
    for (int k = 0; k < 3; ++k) c[k] = slot_[k] >= 0 ? log_value_pairs(size_t(slot_[k]), p, i1, i2, pl, pv) : 0.f;
    log_channels_to_rgb(m_.pre, c, out);
}

}  // namespace btfz
