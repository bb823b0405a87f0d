// Untrusted input: truncations, byte damage and reader limits end in FormatError, never a crash.
#include <catch2/catch.hpp>

#include "btfz/container.hpp"
#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "joint_support.hpp"

using namespace btfz;

namespace {
// joint: Y with joint angular dictionaries of rank 4 of the 6 pairs (spec 6.9, a 1.2 file with DICJ),
// U and V separable (DICT), in layered streams, so the mutations reach the channel records'
// joint_rank, DICJ beside DICT and both location bounds (m1 m2 r and m1 m2 nL nV).
// quant: values as LAYQ codes (spec 6.10, a 1.3 file), so the mutations reach the scales and codes.
// nrmh: the normalisation as NRMH (spec 6.12, a 1.4 file), so they reach its f16 byte planes.
std::vector<uint8_t> small_file(bool compress, bool joint = false, bool quant = false, bool nrmh = false) {
    test::Params p;
    p.width = 9; p.height = 7; p.m1 = 3; p.m2 = 3; p.nL = 3; p.nV = 2; p.K = 2; p.tau = 4;
    WriteOptions o;
    o.tile_patches_x = 2;
    o.tile_patches_y = 2;
    o.compress = compress;
    if (joint) o.streams = StreamEncoding::Layered;
    if (quant) o.value_drop_bits = 6;
    if (nrmh) o.norm_table = NormTable::F16;
    Material m = test::random_material(p, 42);
    if (joint) m.channels[0] = test::random_joint_material(p, 4, 42).channels[0];
    return write_material_memory(m, o);
}
}  // namespace

TEST_CASE("every truncation of a small valid file is rejected with an error") {
    for (int v : {0, 1, 2, 3, 4, 5, 8, 9}) {
        const bool z = v & 1, joint = v & 2, quant = v & 4, nrmh = v & 8;
        const std::vector<uint8_t> f = small_file(z, joint, quant, nrmh);
        REQUIRE_NOTHROW(read_material_memory(f.data(), f.size()));
        for (size_t n = 0; n < f.size(); ++n) {
            INFO("length " << n << " of " << f.size());
            std::vector<uint8_t> t(f.begin(), f.begin() + n);  // own buffer: overreads would show under ASan
            try {
                read_material_memory(t.data(), t.size());
                FAIL("truncated file accepted");
            } catch (const FormatError& e) {
                REQUIRE(e.kind == ErrorKind::Truncated);
                REQUIRE(std::string(e.what()).find("at byte") != std::string::npos);
            }
            const ValidationResult r = validate_memory(t.data(), t.size());
            REQUIRE(!r.valid());
            REQUIRE((r.messages.back().id == issue::kFileTooShort || r.messages.back().id == issue::kTruncated));
        }
    }
}

TEST_CASE("a truncated file is reported as truncated, with the offset where it ends") {
    const std::vector<uint8_t> f = small_file(true);
    try {
        read_material_memory(f.data(), f.size() - 10);
        FAIL();
    } catch (const FormatError& e) {
        REQUIRE(e.kind == ErrorKind::Truncated);
        REQUIRE(e.issue_id == issue::kTruncated);
        REQUIRE(e.offset == f.size() - 10);
    }
}

TEST_CASE("damaging any byte never crashes the reader or the validator") {
    for (int v : {0, 1, 2, 3, 4, 5, 8, 9}) {
        const bool z = v & 1, joint = v & 2, quant = v & 4, nrmh = v & 8;
        INFO("zstd " << z << " joint " << joint << " quantised " << quant << " nrmh " << nrmh);
        const std::vector<uint8_t> f = small_file(z, joint, quant, nrmh);
        size_t rejected = 0;
        for (size_t i = 0; i < f.size(); ++i) {
            for (uint8_t x : {uint8_t(0xFF), uint8_t(0x01)}) {
                std::vector<uint8_t> d = f;
                d[i] ^= x;
                bool ok = true;
                try {
                    read_material_memory(d.data(), d.size());
                } catch (const FormatError&) {
                    ok = false;
                }
                const bool valid = validate_memory(d.data(), d.size()).valid();
                REQUIRE(ok == valid);  // the validator accepts exactly what the reader accepts
                rejected += !ok;
            }
        }
        // Only padding between payloads is outside every checksum.
        CHECK(rejected > f.size());
    }
}

TEST_CASE("reader limits are enforced before allocation") {
    const std::vector<uint8_t> f = small_file(false);
    ReadLimits lim;
    lim.max_chunk_bytes = 16;
    try {
        read_material_memory(f.data(), f.size(), lim);
        FAIL();
    } catch (const FormatError& e) {
        REQUIRE(e.kind == ErrorKind::Limits);
        REQUIRE(e.issue_id == issue::kReaderLimit);
    }
    lim = ReadLimits{};
    lim.max_chunks = 3;
    REQUIRE_THROWS_AS(read_material_memory(f.data(), f.size(), lim), FormatError);
}

TEST_CASE("a claimed huge size is refused without allocating it") {
    // One MEMB chunk claiming 2^40 uncompressed bytes: the reader must compare with what META
    // implies (or its limits) instead of allocating.
    std::vector<uint8_t> f = small_file(false);
    auto r = Reader::open_memory(f.data(), f.size());
    size_t memb = 0;
    while (r->chunks()[memb].type_name() != "MEMB") ++memb;
    const uint64_t e = r->chunks()[memb].entry_offset;
    for (int k = 0; k < 8; ++k) f[e + 32 + k] = uint8_t((uint64_t(1) << 40) >> (8 * k));
    f[e + 5] = 1;  // zstd, so stored != uncompressed is allowed
    // Re-seal so only the size is wrong.
    reseal(f);
    try {
        read_material_memory(f.data(), f.size());
        FAIL();
    } catch (const FormatError& e) {
        REQUIRE((e.issue_id == issue::kReaderLimit || e.issue_id == issue::kStreamPatchSize));
    }
}

TEST_CASE("metadata claiming billions of patches is refused without allocating them") {
    // 196605 x 196605 texels in 3 x 3 patches = 65535^2 patches, all in one tile: the MEMB chunk
    // of that tile must be 4.3 GB, the file's is 4 bytes, and that comparison must come first.
    test::Params p;
    p.width = 6; p.height = 5; p.m1 = 3; p.m2 = 3; p.nL = 2; p.nV = 2; p.K = 2; p.tau = 2;
    WriteOptions o;
    o.compress = false;
    std::vector<uint8_t> f = write_material_memory(test::random_material(p, 3), o);
    auto r = Reader::open_memory(f.data(), f.size());
    const uint64_t meta = r->chunks()[0].offset;
    r.reset();
    auto put = [&](uint64_t off, uint32_t v) { for (int k = 0; k < 4; ++k) f[size_t(off) + k] = uint8_t(v >> (8 * k)); };
    put(meta + 0, 196605);
    put(meta + 4, 196605);
    put(meta + 32, 65535);
    put(meta + 36, 65535);
    reseal(f);
    try {
        read_material_memory(f.data(), f.size());
        FAIL();
    } catch (const FormatError& e) {
        REQUIRE(e.issue_id == issue::kStreamPatchSize);
    }
    const ValidationResult v = validate_memory(f.data(), f.size());
    REQUIRE(!v.valid());
}
