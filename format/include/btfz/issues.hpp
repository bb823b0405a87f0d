// Validator issue ids of spec/btfz-v1.md section "Validation". Ids are stable: a number is never
// reused for another meaning. The thousands digit names the spec section the check belongs to.
#pragma once

#include <cstdint>

namespace btfz {

enum class Severity : uint8_t { Warning = 0, Error = 1, Fatal = 2 };

namespace issue {
// 1xxx file
constexpr int kFileTooShort = 1001;         // fatal: shorter than the 64-byte header
// 2xxx header
constexpr int kBadIdentifier = 2001;        // fatal
constexpr int kTranslatedIdentifier = 2002; // fatal: identifier damaged by newline or 7-bit translation
constexpr int kUnsupportedMajor = 2003;     // fatal
constexpr int kNewerMinor = 2004;           // warning
constexpr int kHeaderChecksum = 2005;       // fatal
constexpr int kTruncated = 2006;            // fatal: file shorter than file_bytes
constexpr int kTrailingBytes = 2007;        // error: file longer than file_bytes
constexpr int kHeaderReserved = 2008;       // error
constexpr int kUnknownKind = 2009;          // fatal
constexpr int kMinorTooOld = 2010;          // error: a chunk type newer than the file's minor version (LAYL/LAYV, DICJ, LAYQ/CHRM, NRMH)
// 3xxx chunk index
constexpr int kIndexBounds = 3001;          // fatal: index outside the file or too many chunks
constexpr int kIndexChecksum = 3002;        // fatal
constexpr int kChunkBounds = 3003;          // error: payload outside the file
constexpr int kChunkAlignment = 3004;       // error
constexpr int kChunkOverlap = 3005;         // error
constexpr int kUnknownCompression = 3006;   // error
constexpr int kEntryReserved = 3007;        // error
constexpr int kStoredSizeMismatch = 3008;   // error: uncompressed chunk with stored != uncompressed
constexpr int kUnknownCritical = 3009;      // fatal
constexpr int kUnknownSkippable = 3010;     // warning
constexpr int kBadChunkType = 3011;         // error: type code is not four ASCII letters
constexpr int kChunkNotAllowed = 3012;      // error: known type in the wrong kind of file
constexpr int kReaderLimit = 3013;          // fatal: a size exceeds the reader's limits
constexpr int kChunkTarget = 3014;          // error: channel or tile field wrong for the type
// 4xxx chunk payload
constexpr int kChunkChecksum = 4001;        // error
constexpr int kDecompression = 4002;        // error
// 5xxx metadata (META, EMET)
constexpr int kMetaCount = 5001;            // fatal: missing or repeated
constexpr int kMetaSize = 5002;             // fatal
constexpr int kMetaDimensions = 5003;       // fatal
constexpr int kMetaChannels = 5004;         // fatal
constexpr int kMetaTau = 5005;              // error
constexpr int kMetaReserved = 5006;         // error
constexpr int kMetaDirections = 5007;       // error
constexpr int kMetaInterpolation = 5008;    // error
constexpr int kMetaEpsilon = 5009;          // error
constexpr int kMetaEnsembleSource = 5010;   // fatal
constexpr int kMetaText = 5011;             // warning: writer or settings not valid UTF-8
constexpr int kChroma = 5013;              // error: CHRM repeated, of the wrong size, unknown model, nonzero reserved, or without YUV / log_epsilon (spec 6.11)
constexpr int kJointRank = 5012;            // fatal: joint_rank > nL*nV (spec 6.9)
// 6xxx normalisation
constexpr int kNormPresence = 6001;         // error: NORM / NRMH missing though normalised, present though not, repeated, or both
constexpr int kNormSize = 6002;             // error
constexpr int kNormValues = 6003;           // error
constexpr int kNormHalfSize = 6004;         // error: NRMH size not 4 nL nV (spec 6.12)
constexpr int kNormHalfValues = 6005;       // error: NRMH mean Inf or NaN, or stddev Inf, NaN, 0 or negative (spec 6.12)
// 7xxx dictionaries and ensemble references
constexpr int kDictPresence = 7001;         // error
constexpr int kDictSize = 7002;             // error
constexpr int kDictValues = 7003;           // error: non-finite
constexpr int kDictOrthonormal = 7004;      // warning
constexpr int kEnsrPresence = 7005;         // error
constexpr int kEnsrMalformed = 7006;        // error
constexpr int kEnsembleNotFound = 7007;     // warning in validate, an error for a reader
constexpr int kEnsembleMismatch = 7008;     // error: referenced ensemble has another shape or channels
// 8xxx coefficient streams
constexpr int kStreamPresence = 8001;       // error: missing or repeated stream chunk of a tile
constexpr int kStreamPatchSize = 8002;      // error: MEMB or CNTS size != patches in the tile
constexpr int kMembership = 8003;           // error: membership >= K
constexpr int kCount = 8004;                // error: count > tau
constexpr int kCoefficientSize = 8005;      // error: LOCS or VALS size != sum of counts
constexpr int kLocationRange = 8006;        // error
constexpr int kLocationDuplicate = 8007;    // error
constexpr int kValueOrder = 8008;           // error: not by decreasing |value|
constexpr int kValueFinite = 8009;          // error
constexpr int kLayeredMixed = 8010;         // error: a tile's location and value chunks differ in encoding
constexpr int kLayeredOrder = 8011;         // error: layered locations not increasing within a layer
constexpr int kQuantHeader = 8012;          // error: LAYQ drop_bits not 1..10, reserved byte not 0, or a scale 0, negative, Inf or NaN
constexpr int kQuantCode = 8013;            // error: a LAYQ code whose k << drop_bits is not < its patch's scale (magnitude <= 0)
constexpr int kQuantScale = 8014;           // error: no code of a LAYQ patch has k = 0 (the scale is not the patch's largest magnitude)
}  // namespace issue

}  // namespace btfz
