// The GPU upload layout of a material: one array of 32-bit words that shaders/btfz_decode.glsl
// reads directly. Streams are the file's raw streams (fp16 dictionaries and values, 3-byte
// locations, 1-byte memberships) plus a per-patch offset table, so an engine copies them from the
// decompressed tiles without conversion. Pure CPU code: engines upload with their own Vulkan/GL.
#pragma once

#include <cstdint>
#include <vector>

#include "btfz/model.hpp"

namespace btfz {

// Header word indices (see shaders/btfz_decode.glsl, which mirrors these numbers).
enum GpuHeader : uint32_t {
    kGpuMagic = 0,        // 0x7a667462 "btfz"
    kGpuChannels = 1,     // channels present (1..3)
    kGpuWidth = 2,
    kGpuHeight = 3,
    kGpuM1 = 4,
    kGpuM2 = 5,
    kGpuNL = 6,
    kGpuNV = 7,
    kGpuK = 8,
    kGpuPatchesX = 9,
    kGpuFlags = 10,       // bit 0 log, bit 1 yuv, bit 2 normalize, bit 3 has rgb (Y,U,V or R,G,B all present)
    kGpuLogEpsilon = 11,  // float bits
    kGpuLights = 12,      // word offset of nL unit vectors (x, y, z floats)
    kGpuViews = 13,       // word offset of nV unit vectors
    kGpuMean = 14,        // word offset of nL*nV floats (j = l + nL*v)
    kGpuStd = 15,
    kGpuChannelBase = 16, // 8 words per channel slot c = 0..2 (slot = colour index: Y/R 0, U/G 1, V/B 2)
    kGpuHeaderWords = 40,
};
// Per channel slot, at kGpuChannelBase + 8 * slot:
enum GpuChannel : uint32_t {
    kChPresent = 0,   // 1 when the channel exists
    kChDict = 1,      // word offset of fp16 dictionaries: modes 1..4, each K*n*n halves, column-major per k
    kChOffsets = 2,   // word offset of patch_count + 1 uints: first coefficient of each patch
    kChMembership = 3,// word offset of patch_count bytes
    kChLocations = 4, // word offset of 3 bytes per coefficient (little-endian linear index)
    kChValues = 5,    // word offset of fp16 values
    kChTau = 6,
};

constexpr uint32_t kGpuMagicValue = 0x7a667462u;

// Builds the upload array. Channels are placed by colour index (Y,U,V or R,G,B).
std::vector<uint32_t> pack_gpu_material(const Material& m);

}  // namespace btfz
