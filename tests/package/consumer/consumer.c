/* consumer.c: checks the linked library's version, then evaluates a material through the C API and
 * again from its raw streams with the formula of spec section 8.1, written here independently.
 *   consumer FILE.btfz EXPECTED_VERSION        exit 0 when everything agrees */
#include <stdio.h>
#include <string.h>

#include "btfz/btfz.h"

/* IEEE binary16 -> float (spec 1: values are little-endian f16), by bits: no libm needed. */
static float half_to_float(uint16_t h) {
    const uint32_t sign = (uint32_t)(h & 0x8000u) << 16, e = (h >> 10) & 31u, m = h & 1023u;
    uint32_t x;
    float f;
    if (e == 0) {
        f = (float)m * (1.0f / 16777216.0f); /* subnormal: m 2^-24, exact */
        return sign ? -f : f;
    }
    x = e == 31 ? (sign | 0x7f800000u | (m << 13)) : (sign | ((e + 112u) << 23) | (m << 13));
    memcpy(&f, &x, 4);
    return f;
}

static double absd(double a) { return a < 0 ? -a : a; }

int main(int argc, char** argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: consumer FILE.btfz EXPECTED_VERSION\n");
        return 1;
    }
    if (strcmp(btfz_version(), BTFZ_VERSION) != 0 || strcmp(btfz_version(), argv[2]) != 0 ||
        btfz_c_api_version() != BTFZ_C_API_VERSION) {
        fprintf(stderr, "consumer: library %s (C API %d), header %s, expected %s\n", btfz_version(),
                btfz_c_api_version(), BTFZ_VERSION, argv[2]);
        return 2;
    }
    btfz_file* f = NULL;
    int r = btfz_open_file(argv[1], NULL, &f);
    if (r != BTFZ_OK) {
        fprintf(stderr, "consumer: %s: %s\n", argv[1], btfz_error_message());
        return 2;
    }
    btfz_info in;
    btfz_get_info(f, &in);
    double worst = 0;
    unsigned checked = 0;
    for (uint32_t c = 0; c < in.channel_count; ++c) {
        const void *memb, *first, *loc, *val;
        const uint16_t* dict;
        uint64_t n, ndict;
        if (btfz_get_stream(f, c, BTFZ_STREAM_MEMBERSHIP, &memb, &n) || btfz_get_stream(f, c, BTFZ_STREAM_FIRST, &first, &n) ||
            btfz_get_stream(f, c, BTFZ_STREAM_LOCATIONS, &loc, &n) || btfz_get_stream(f, c, BTFZ_STREAM_VALUES, &val, &n) ||
            btfz_get_dictionary(f, c, &dict, &ndict)) {
            fprintf(stderr, "consumer: streams of channel %u: %s\n", c, btfz_error_message());
            btfz_close(f);
            return 2;
        }
        const uint32_t m1 = in.m1, m2 = in.m2, nL = in.light_count, nV = in.view_count, K = in.K;
        for (uint32_t y = 0; y < in.height; y += 3)
            for (uint32_t x = 0; x < in.width; x += 2)
                for (uint32_t l = 0; l < nL; ++l)
                    for (uint32_t v = 0; v < nV; ++v) {
                        const uint32_t p = x / m1 + in.patches_x * (y / m2);
                        const uint32_t k = ((const uint8_t*)memb)[p];
                        uint32_t q0, q1;
                        memcpy(&q0, (const uint8_t*)first + 4 * p, 4);
                        memcpy(&q1, (const uint8_t*)first + 4 * p + 4, 4);
                        /* DICT (spec 6.3): all mode-1 matrices, then modes 2, 3, 4; column-major. */
                        const uint16_t* U1 = dict + (size_t)k * m1 * m1;
                        const uint16_t* U2 = dict + (size_t)K * m1 * m1 + (size_t)k * m2 * m2;
                        const uint16_t* U3 = dict + (size_t)K * (m1 * m1 + m2 * m2) + (size_t)k * nL * nL;
                        const uint16_t* U4 = dict + (size_t)K * (m1 * m1 + m2 * m2 + nL * nL) + (size_t)k * nV * nV;
                        double sum = 0;
                        for (uint32_t q = q0; q < q1; ++q) {
                            const uint8_t* b = (const uint8_t*)loc + 3 * (size_t)q;
                            uint32_t idx = b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16;
                            uint16_t s;
                            memcpy(&s, (const uint8_t*)val + 2 * (size_t)q, 2);
                            const uint32_t l1 = idx % m1, l2 = (idx / m1) % m2, l3 = (idx / (m1 * m2)) % nL,
                                           l4 = idx / (m1 * m2 * nL);
                            sum += (double)half_to_float(s) * half_to_float(U1[l1 * m1 + x % m1]) *
                                   half_to_float(U2[l2 * m2 + y % m2]) * half_to_float(U3[l3 * nL + l]) *
                                   half_to_float(U4[l4 * nV + v]);
                        }
                        float got;
                        if (btfz_eval_channel(f, c, x, y, l, v, &got) != BTFZ_OK) {
                            fprintf(stderr, "consumer: eval: %s\n", btfz_error_message());
                            btfz_close(f);
                            return 2;
                        }
                        const double d = absd(got - sum) / (1.0 + absd(sum));
                        if (d > worst) worst = d;
                        ++checked;
                    }
    }
    btfz_close(f);
    printf("btfz %s: %u values, largest relative difference to spec 8.1 %.3g\n", btfz_version(), checked, worst);
    return worst < 1e-5 && checked > 0 ? 0 : 3;
}
