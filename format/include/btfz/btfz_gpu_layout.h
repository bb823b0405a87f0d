/* btfz_gpu_layout.h: the GPU word layout of a material (spec section 8.4), written once for C, C++
 * and GLSL. btfz_get_gpu_words (btfz.h) and btfz::pack_gpu_material (gpu_layout.hpp) produce it;
 * btfz_decode.glsl reads it. Only preprocessor definitions with unsigned literals, so the same text
 * is valid C99, C++ and GLSL (4.50 and ES 3.10).
 *
 * The material is one array of 32-bit little-endian words: a header of BTFZ_GPU_HEADER_WORDS words,
 * then the blocks the header points to (word offsets from the start of the array). */
#ifndef BTFZ_GPU_LAYOUT_H
#define BTFZ_GPU_LAYOUT_H

/* Header words. */
#define BTFZ_GPU_MAGIC 0u         /* BTFZ_GPU_MAGIC_VALUE, the bytes "btfz" */
#define BTFZ_GPU_CHANNELS 1u      /* channels present, 1..3 */
#define BTFZ_GPU_WIDTH 2u         /* texels */
#define BTFZ_GPU_HEIGHT 3u
#define BTFZ_GPU_M1 4u            /* patch size */
#define BTFZ_GPU_M2 5u
#define BTFZ_GPU_NL 6u            /* lights, views */
#define BTFZ_GPU_NV 7u
#define BTFZ_GPU_K 8u             /* dictionaries per channel */
#define BTFZ_GPU_PATCHES_X 9u     /* ceil(width / m1) */
#define BTFZ_GPU_FLAGS 10u        /* BTFZ_GPU_FLAG_* */
#define BTFZ_GPU_LOG_EPSILON 11u  /* float bits */
#define BTFZ_GPU_LIGHTS 12u       /* offset of nL unit vectors, 3 floats (x, y, z) each */
#define BTFZ_GPU_VIEWS 13u        /* offset of nV unit vectors */
#define BTFZ_GPU_MEAN 14u         /* offset of nL nV floats, j = l + nL v (0 when not normalised) */
#define BTFZ_GPU_STD 15u          /* offset of nL nV floats (1 when not normalised) */
#define BTFZ_GPU_CHANNEL_BASE 16u /* channel slot s = 0, 1, 2 (Y/R, U/G, V/B) at BASE + STRIDE s */
#define BTFZ_GPU_CHANNEL_STRIDE 8u
#define BTFZ_GPU_HEADER_WORDS 40u

/* Words of one channel slot, relative to BTFZ_GPU_CHANNEL_BASE + BTFZ_GPU_CHANNEL_STRIDE s. An
 * absent channel has all eight words 0. */
#define BTFZ_GPU_CH_PRESENT 0u    /* 1 when the channel exists */
#define BTFZ_GPU_CH_DICT 1u       /* offset of the fp16 dictionaries, two per word (low half first): the
                                     DICT layout of spec 6.3 (modes 1..4, K n^2 each, column-major), or
                                     for a joint channel the DICJ layout of spec 6.9 (modes 1, 2, then K
                                     matrices J of A x r, A = nL nV, column-major) */
#define BTFZ_GPU_CH_OFFSETS 2u    /* offset of patches + 1 words: first coefficient of each patch */
#define BTFZ_GPU_CH_MEMBERSHIP 3u /* offset of one byte per patch, four per word (low byte first) */
#define BTFZ_GPU_CH_LOCATIONS 4u  /* offset of 3 bytes per coefficient (u24, spec 6.6), packed as bytes */
#define BTFZ_GPU_CH_VALUES 5u     /* offset of fp16 values, two per word (low half first) */
#define BTFZ_GPU_CH_TAU 6u
#define BTFZ_GPU_CH_JOINT_RANK 7u /* 0: separable; r > 0: joint angular kind with r atoms (spec 6.9) */

/* Half-element offsets inside a channel's dictionary block of dictionary k (K per channel):
 *   mode 1: k m1^2                     mode 2: K m1^2 + k m2^2
 *   separable: mode 3: K (m1^2 + m2^2) + k nL^2,  mode 4: K (m1^2 + m2^2 + nL^2) + k nV^2
 *   joint:     J:      K (m1^2 + m2^2) + k A r,   J(k)[j, a] at that offset + a A + j, j = l + nL v */
/* BTFZ_GPU_FLAGS bits: 0 log, 1 YUV, 2 per-angle normalisation (as META, spec 6.1), 3 all three
 * colour channels present, 4 ratio chroma (CHRM, spec 6.11). */
#define BTFZ_GPU_FLAG_LOG 1u
#define BTFZ_GPU_FLAG_YUV 2u
#define BTFZ_GPU_FLAG_NORMALIZE 4u
#define BTFZ_GPU_FLAG_RGB 8u
#define BTFZ_GPU_FLAG_RATIO 16u

#define BTFZ_GPU_MAGIC_VALUE 0x7a667462u

#endif /* BTFZ_GPU_LAYOUT_H */
