// The GPU upload layout of a material (spec section 8.4): one array of 32-bit words that
// btfz_decode.glsl reads directly. Streams are the file's raw streams (fp16 dictionaries and values, 3-byte
// locations, 1-byte memberships) plus a per-patch offset table, so an engine copies them from the
// decompressed tiles without conversion. Pure CPU code: engines upload with their own Vulkan/GL.
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/btfz_gpu_layout.h"
#include "btfz/model.hpp"

namespace btfz {

// Word indices: the C++ names of btfz_gpu_layout.h, the one definition shared with C and GLSL
// (documented in spec section 8.4).
enum GpuHeader : uint32_t {
    kGpuMagic = BTFZ_GPU_MAGIC,
    kGpuChannels = BTFZ_GPU_CHANNELS,
    kGpuWidth = BTFZ_GPU_WIDTH,
    kGpuHeight = BTFZ_GPU_HEIGHT,
    kGpuM1 = BTFZ_GPU_M1,
    kGpuM2 = BTFZ_GPU_M2,
    kGpuNL = BTFZ_GPU_NL,
    kGpuNV = BTFZ_GPU_NV,
    kGpuK = BTFZ_GPU_K,
    kGpuPatchesX = BTFZ_GPU_PATCHES_X,
    kGpuFlags = BTFZ_GPU_FLAGS,
    kGpuLogEpsilon = BTFZ_GPU_LOG_EPSILON,
    kGpuLights = BTFZ_GPU_LIGHTS,
    kGpuViews = BTFZ_GPU_VIEWS,
    kGpuMean = BTFZ_GPU_MEAN,
    kGpuStd = BTFZ_GPU_STD,
    kGpuChannelBase = BTFZ_GPU_CHANNEL_BASE,  // BTFZ_GPU_CHANNEL_STRIDE words per slot
    kGpuHeaderWords = BTFZ_GPU_HEADER_WORDS,
};
enum GpuChannel : uint32_t {
    kChPresent = BTFZ_GPU_CH_PRESENT,
    kChDict = BTFZ_GPU_CH_DICT,
    kChOffsets = BTFZ_GPU_CH_OFFSETS,
    kChMembership = BTFZ_GPU_CH_MEMBERSHIP,
    kChLocations = BTFZ_GPU_CH_LOCATIONS,
    kChValues = BTFZ_GPU_CH_VALUES,
    kChTau = BTFZ_GPU_CH_TAU,
    kChJointRank = BTFZ_GPU_CH_JOINT_RANK,
};

constexpr uint32_t kGpuMagicValue = BTFZ_GPU_MAGIC_VALUE;

// Builds the upload array. Channels are placed by colour index (Y,U,V or R,G,B).
std::vector<uint32_t> pack_gpu_material(const Material& m);

}  // namespace btfz
