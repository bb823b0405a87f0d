// Byte layout constants of the .btfz container v1, named as in spec/btfz-v1.md. The spec is the
// authority; this header only gives its numbers names so the reader, writer, validator and the
// conformance generator cannot disagree.
#pragma once

#include <cstdint>

namespace btfz::layout {

// Section "Identifier": non-ASCII first byte (7-bit transfers), CR LF (CRLF <-> LF translation),
// SUB (stops DOS `type`), final LF (LF -> CRLF translation). The '1' is the major version.
constexpr uint8_t kIdentifier[12] = {0xAB, 'B', 'T', 'F', 'Z', ' ', '1', 0xBB, 0x0D, 0x0A, 0x1A, 0x0A};

constexpr uint16_t kVersionMajor = 1;
// Files without v1.1 features are written as 1.0 (byte-identical to v1.0 writers); files with the
// layered stream encoding (section 6.8) as 1.1; files with joint angular dictionaries (section 6.9,
// layered or not) as 1.2; files with quantised values (LAYQ, section 6.10) or ratio chroma (CHRM,
// section 6.11) as 1.3; files with the f16 normalisation table (NRMH, section 6.12) as 1.4. This
// reader implements up to kReaderMinor.
constexpr uint16_t kVersionMinor = 0;
constexpr uint16_t kVersionMinorLayered = 1;
constexpr uint16_t kVersionMinorJoint = 2;
constexpr uint16_t kVersionMinorChroma = 3;  // CHRM (section 6.11): the ratio-chroma working space
constexpr uint16_t kVersionMinorQuantised = 3;
constexpr uint16_t kVersionMinorNormHalf = 4;  // NRMH (section 6.12): the f16 normalisation table
constexpr uint16_t kReaderMinor = 4;

enum FileKind : uint32_t { kKindMaterial = 1, kKindEnsemble = 2 };

// Section "Header" (64 bytes at offset 0).
constexpr uint32_t kHeaderBytes = 64;
namespace header {
constexpr uint32_t identifier = 0, version_major = 12, version_minor = 14, kind = 16, flags = 20,
                   file_bytes = 24, index_offset = 32, chunk_count = 40, index_checksum = 44,
                   reserved = 48, header_checksum = 60;
}

// Section "Chunk index": chunk_count entries of 40 bytes.
constexpr uint32_t kEntryBytes = 40;
namespace entry {
constexpr uint32_t type = 0, channel = 4, compression = 5, flags = 6, tile = 8, checksum = 12,
                   offset = 16, stored_bytes = 24, uncompressed_bytes = 32;
}
constexpr uint8_t kNoChannel = 0xFF;
constexpr uint32_t kNoTile = 0xFFFFFFFFu;

enum Compression : uint8_t { kCompressionNone = 0, kCompressionZstd = 1 };

// Section "Alignment": every payload (and the index) starts at a multiple of this.
constexpr uint64_t kAlignment = 64;

// Section "Chunk types". First byte upper case: critical; lower case: skippable.
constexpr uint32_t fourcc(char a, char b, char c, char d) {
    return uint32_t(uint8_t(a)) | uint32_t(uint8_t(b)) << 8 | uint32_t(uint8_t(c)) << 16 |
           uint32_t(uint8_t(d)) << 24;
}
constexpr uint32_t kMETA = fourcc('M', 'E', 'T', 'A');  // material metadata
constexpr uint32_t kNORM = fourcc('N', 'O', 'R', 'M');  // per-angle normalisation
constexpr uint32_t kDICT = fourcc('D', 'I', 'C', 'T');  // fp16 dictionary ensemble of one channel
constexpr uint32_t kENSR = fourcc('E', 'N', 'S', 'R');  // reference to an external ensemble file
constexpr uint32_t kMEMB = fourcc('M', 'E', 'M', 'B');  // membership stream, one tile
constexpr uint32_t kCNTS = fourcc('C', 'N', 'T', 'S');  // coefficient-count stream, one tile
constexpr uint32_t kLOCS = fourcc('L', 'O', 'C', 'S');  // location stream, one tile
constexpr uint32_t kVALS = fourcc('V', 'A', 'L', 'S');  // value stream, one tile
// v1.1 (section 6.8): the layered encoding of LOCS and VALS, critical so a 1.0 reader refuses it.
constexpr uint32_t kLAYL = fourcc('L', 'A', 'Y', 'L');  // layered location stream, one tile
constexpr uint32_t kLAYV = fourcc('L', 'A', 'Y', 'V');  // layered value stream, one tile
// v1.3 (section 6.10): quantised values (u8 codes, a per-patch f16 scale), in place of LAYV with LAYL.
constexpr uint32_t kLAYQ = fourcc('L', 'A', 'Y', 'Q');
// v1.2 (section 6.9): joint angular dictionaries of one channel, in place of DICT.
constexpr uint32_t kDICJ = fourcc('D', 'I', 'C', 'J');
// v1.3 (section 6.11): the colour model of the working space, whole file.
constexpr uint32_t kCHRM = fourcc('C', 'H', 'R', 'M');
constexpr uint32_t kChrmBytes = 8;              // u32 model, u32 reserved
constexpr uint32_t kChrmRatio = 1;              // model 1: f(Y), U / (Y + e), V / (Y + e)
// v1.4 (section 6.12): the per-pair normalisation as f16 in two byte planes, in place of NORM:
// 4 nL nV bytes, the high bytes of the 2 nL nV f16 patterns (means, then stddevs), then the low bytes.
constexpr uint32_t kNRMH = fourcc('N', 'R', 'M', 'H');
constexpr uint32_t kEMET = fourcc('E', 'M', 'E', 'T');  // ensemble metadata (ensemble files)
constexpr uint32_t ktrai = fourcc('t', 'r', 'a', 'i');  // training metadata JSON (skippable)

// Section "META".
constexpr uint32_t kMetaFixedBytes = 64;
constexpr uint32_t kMetaChannelBytes = 16;
constexpr uint64_t kMetaMaxBytes = 16u << 20;  // readers may refuse larger META chunks
namespace meta {
constexpr uint32_t width = 0, height = 4, m1 = 8, m2 = 12, nL = 16, nV = 20, K = 24, channel_count = 28,
                   tile_patches_x = 32, tile_patches_y = 36, preprocess = 40, log_epsilon = 44,
                   interpolation = 48, ensemble_source = 52, reserved0 = 56, reserved = 60;
}
// Channel record (16 bytes), the same layout in META (section 6.1) and EMET (section 7.1); EMET
// keeps error_model and flags reserved (0).
namespace channel {
constexpr uint32_t name = 0, error_model = 1, flags = 2, reserved_byte = 3, tau = 4, epsilon = 8, joint_rank = 12;
}
// joint_rank (v1.2, section 6.9): the channel's dictionary kind, 0 separable (DICT), 1..nL*nV joint
// (DICJ); reserved (0) below 1.2.
constexpr uint8_t kChannelFp16 = 1;  // flags bit 0: the encoder used fp16 dictionaries
enum PreprocessBits : uint32_t { kPreLog = 1, kPreYuv = 2, kPreNormalize = 4, kPreKnown = 7 };
enum Interpolation : uint32_t { kInterpNearestTwo = 0 };
enum EnsembleSource : uint32_t { kEnsembleEmbedded = 0, kEnsembleExternal = 1 };
constexpr uint32_t kMaxChannels = 3;
constexpr uint32_t kMaxK = 256;                  // membership is one byte
constexpr uint64_t kMaxShapeSize = 1u << 24;     // locations are three bytes
constexpr uint32_t kMaxTau = 65535;              // counts are two bytes

// Section "EMET".
constexpr uint32_t kEmetFixedBytes = 32;
namespace emet {
constexpr uint32_t m1 = 0, m2 = 4, nL = 8, nV = 12, K = 16, channel_count = 20, reserved0 = 24, reserved = 28;
}
constexpr uint32_t kEmetChannelBytes = 16;

// Section 6.10 "LAYQ": u8 drop_bits (1..10), u8[3] reserved, f16 scale per patch with a count > 0,
// u8 code per coefficient (bit 7 sign, bits 0..6 k).
constexpr uint32_t kLayqHeaderBytes = 4;
constexpr unsigned kLayqMinDrop = 1, kLayqMaxDrop = 10, kLayqMaxK = 127;

// Section "ENSR".
constexpr uint32_t kHashBytes = 32;  // SHA-256
constexpr uint32_t kEnsrMaxNameBytes = 255;

}  // namespace btfz::layout
