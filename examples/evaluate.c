/* evaluate.c: the smallest engine-side use of btfz, in plain C99 through the C API.
 *
 *   evaluate FILE.btfz OUT.pfm [light_theta light_phi view_theta view_phi]   (degrees)
 *
 * Opens a material, prints its size and channels, evaluates every texel at one pair of
 * directions (SparseBTF Eq. 1 angular interpolation) and writes linear RGB as a PFM image.
 * It also fetches the GPU upload words that shaders/btfz_decode.glsl reads, as an engine would
 * before copying them into a storage buffer. Exit codes: 0 done, 1 usage, 2 cannot read/write. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "btfz/btfz.h"

int main(int argc, char** argv) {
    if (argc != 3 && argc != 7) {
        fprintf(stderr, "usage: evaluate FILE.btfz OUT.pfm [light_theta light_phi view_theta view_phi]\n");
        return 1;
    }
    const float deg = 3.14159265358979f / 180.0f;
    float lt = 30 * deg, lp = 0, vt = 0, vp = 0;
    if (argc == 7) {
        lt = (float)atof(argv[3]) * deg;
        lp = (float)atof(argv[4]) * deg;
        vt = (float)atof(argv[5]) * deg;
        vp = (float)atof(argv[6]) * deg;
    }
    btfz_file* f = NULL;
    int r = btfz_open_file(argv[1], NULL, &f);
    if (r != BTFZ_OK) {
        fprintf(stderr, "evaluate: %s: %s (%s)\n", argv[1], btfz_error_message(), btfz_result_name(r));
        return 2;
    }
    btfz_info info;
    btfz_get_info(f, &info);
    printf("%s: %u x %u texels, %u lights x %u views, K = %u, %u channel(s)\n", argv[1], info.width, info.height,
           info.light_count, info.view_count, info.K, info.channel_count);
    for (uint32_t c = 0; c < info.channel_count; ++c) {
        uint32_t rank = 0;
        if (btfz_get_joint_rank(f, c, &rank) == BTFZ_OK && rank > 0)
            printf("channel %u dictionaries: joint angular, rank %u over the %u light-view pairs (spec 6.9)\n", c, rank,
                   info.light_count * info.view_count);
        else
            printf("channel %u dictionaries: separable (U1, U2, U3, U4)\n", c);
    }

    const uint32_t* words = NULL;
    uint64_t nwords = 0;
    if (btfz_get_gpu_words(f, &words, &nwords) == BTFZ_OK)
        printf("GPU upload: %llu words (%.1f KiB) for btfz_decode.glsl\n", (unsigned long long)nwords, nwords / 256.0);

    float* img = (float*)malloc(sizeof(float) * 3 * (size_t)info.width * info.height);
    if (!img) {
        btfz_close(f);
        return 2;
    }
    for (uint32_t y = 0; y < info.height; ++y)
        for (uint32_t x = 0; x < info.width; ++x) {
            /* PFM rows go bottom to top. */
            float* px = img + 3 * ((size_t)(info.height - 1 - y) * info.width + x);
            r = btfz_eval_direction(f, x, y, lt, lp, vt, vp, px);
            if (r != BTFZ_OK) {
                fprintf(stderr, "evaluate: texel (%u, %u): %s\n", x, y, btfz_error_message());
                free(img);
                btfz_close(f);
                return 2;
            }
        }
    FILE* out = fopen(argv[2], "wb");
    if (!out) {
        fprintf(stderr, "evaluate: cannot write %s\n", argv[2]);
        free(img);
        btfz_close(f);
        return 2;
    }
    fprintf(out, "PF\n%u %u\n-1.0\n", info.width, info.height);
    fwrite(img, sizeof(float), 3 * (size_t)info.width * info.height, out);
    fclose(out);
    printf("%s: linear RGB at light (%.1f, %.1f) view (%.1f, %.1f) degrees\n", argv[2], lt / deg, lp / deg, vt / deg,
           vp / deg);
    free(img);
    btfz_close(f);
    return 0;
}
