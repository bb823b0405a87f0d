// Dictionary kinds per channel (spec 6.9, version 1.2): each META / EMET channel record carries its
// own joint_rank (u32 at offset 12), so Y may be joint while U and V stay separable. Round trips of
// mixed materials and ensembles, the per-channel checks with their ids, the evaluator against the
// direct sums, and the C API.
#include <catch2/catch.hpp>

#include "btfz/btfz.h"
#include "btfz/container.hpp"
#include "btfz/evaluate.hpp"
#include "btfz/gpu_layout.hpp"
#include "btfz/info.hpp"
#include "btfz/layout.hpp"
#include "btfz/reader.hpp"
#include "btfz/stream_writer.hpp"
#include "btfz/validate.hpp"
#include "joint_decode_support.hpp"
#include "joint_support.hpp"

using namespace btfz;
namespace lay = btfz::layout;
using btfz::test::index_of;
using btfz::test::payload_offset;

namespace {
// Y joint of rank 4 (core m1 m2 r = 36), U and V separable (core m1 m2 nL nV = 54).
Material mixed_material(uint32_t seed, uint32_t r = 4) {
    Material m = test::random_material(test::small_joint_params(), seed);
    m.channels[0] = test::random_joint_material(test::small_joint_params(), r, seed + 1).channels[0];
    return m;
}
void require_same(const Material& a, const Material& b) {
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        const SparseChannel& x = a.channels[c];
        const SparseChannel& y = b.channels[c];
        REQUIRE(x.name == y.name);
        REQUIRE(x.tau == y.tau);
        REQUIRE(x.membership == y.membership);
        REQUIRE(x.counts == y.counts);
        REQUIRE(x.locations == y.locations);
        REQUIRE(x.values == y.values);
        REQUIRE(x.ensemble.joint_rank == y.ensemble.joint_rank);
        for (int j = 0; j < 4; ++j) REQUIRE(x.ensemble.mode[j] == y.ensemble.mode[j]);
    }
}
using test::first_error;
std::vector<uint8_t> file_of(const std::vector<RawChunk>& c) {
    return assemble(c, AssembleOptions{lay::kKindMaterial, lay::kVersionMinorJoint, false, 0});
}
}  // namespace

TEST_CASE("mixed kinds: Y joint and U V separable round-trip plain and layered (records and chunks and info)") {
    const Material m = mixed_material(21);
    for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered})
        for (bool compress : {false, true}) {
            const std::vector<uint8_t> f = write_material_memory(m, test::small_joint_options(s, compress));
            REQUIRE(test::minor_of(f) == lay::kVersionMinorJoint);
            REQUIRE(validate_memory(f.data(), f.size()).messages.empty());
            auto r = Reader::open_memory(f.data(), f.size());
            const ChunkInfo& meta = r->chunks()[0];
            REQUIRE(meta.type_name() == "META");
            if (!compress) {
                REQUIRE(test::u32_at(f, meta.offset + 56) == 0);  // reserved again (was the per-file rank)
                REQUIRE(test::u32_at(f, meta.offset + 64 + 12) == 4);
                REQUIRE(test::u32_at(f, meta.offset + 64 + 16 + 12) == 0);
                REQUIRE(test::u32_at(f, meta.offset + 64 + 32 + 12) == 0);
            }
            int dicj = 0, dict = 0;
            for (const auto& c : r->chunks()) {
                if (c.type_name() == "DICJ") {
                    ++dicj;
                    REQUIRE(c.channel == 0);
                    REQUIRE(c.uncompressed_bytes == 2 * 2 * (9 + 9 + 6 * 4));
                }
                if (c.type_name() == "DICT") {
                    ++dict;
                    REQUIRE(c.channel != 0);
                    REQUIRE(c.uncompressed_bytes == 2 * 2 * (9 + 9 + 9 + 4));
                }
            }
            REQUIRE(dicj == 1);
            REQUIRE(dict == 2);
            require_same(m, read_material_memory(f.data(), f.size()));
        }
    const std::vector<uint8_t> f = write_material_memory(m, test::small_joint_options(StreamEncoding::Plain, false));
    const std::string text = info_text_memory(f.data(), f.size());
    REQUIRE(text.find("dictionary kind: mixed per channel: Y joint rank 4, U separable, V separable (nL x nV = 6 (light, view) pairs)\n") !=
            std::string::npos);
    const std::string json = info_json_memory(f.data(), f.size());
    REQUIRE(json.find("\"dictionary_kind\": \"mixed\", \"joint_rank\": 4,") != std::string::npos);
    REQUIRE(json.find("\"dictionary_kind\": \"joint\", \"joint_rank\": 4,") != std::string::npos);      // Y
    REQUIRE(json.find("\"dictionary_kind\": \"separable\", \"joint_rank\": 0,") != std::string::npos);  // U, V
    // Storage formula per channel by its own kind: 168 (Y joint) + 2 x 124 (U, V separable).
    REQUIRE(json.find("\"dictionary_bytes\": 416,") != std::string::npos);
}

TEST_CASE("mixed kinds: a separable location bound on U and V and the joint one on Y") {
    Material m = mixed_material(23);
    // 40 is >= m1 m2 r = 36 (Y's joint core) but < 54 (U's separable core): fine on U.
    for (size_t q = 0; q < m.channels[1].locations.size(); ++q) {
        if (m.channels[1].counts[0] == 0) break;
        m.channels[1].locations[0] = 40;
        break;
    }
    const std::vector<uint8_t> f = write_material_memory(m, test::small_joint_options(StreamEncoding::Plain, false));
    REQUIRE(validate_memory(f.data(), f.size()).valid());
    Material bad = m;
    REQUIRE(!bad.channels[0].locations.empty());
    bad.channels[0].locations[0] = 40;
    REQUIRE_THROWS_WITH(write_material_memory(bad, test::small_joint_options(StreamEncoding::Plain, false)), Catch::Contains("channel Y: a location is >= m1*m2*r"));
    bad = m;
    bad.channels[2].ensemble.joint_rank = 7;  // > nL nV = 6
    REQUIRE_THROWS_WITH(write_material_memory(bad, test::small_joint_options(StreamEncoding::Plain, false)), Catch::Contains("channel V: joint rank 7 exceeds nL*nV"));
}

TEST_CASE("mixed kinds: each per-channel check with its id and position") {
    const Material m = mixed_material(25);
    const std::vector<RawChunk> chunks = material_chunks(m, test::small_joint_options(StreamEncoding::Plain, false));
    REQUIRE(first_error(file_of(chunks)) == 0);
    const std::vector<uint8_t> good = file_of(chunks);
    SECTION("7001: DICT for the joint channel Y") {
        std::vector<RawChunk> c = chunks;
        const size_t d = index_of(c, lay::kDICJ, 0);
        c[d].type = lay::kDICT;
        int64_t off = 0;
        REQUIRE(first_error(file_of(c), &off) == issue::kDictPresence);
        REQUIRE(off == int64_t(64 + 40 * d));
    }
    SECTION("7001: DICJ for the separable channel U") {
        std::vector<RawChunk> c = chunks;
        const size_t d = index_of(c, lay::kDICT, 1);
        c[d].type = lay::kDICJ;
        int64_t off = 0;
        REQUIRE(first_error(file_of(c), &off) == issue::kDictPresence);
        REQUIRE(off == int64_t(64 + 40 * d));
    }
    SECTION("7001: U's record says joint, its chunk is DICT") {
        std::vector<RawChunk> c = chunks;
        c[0].payload[64 + 16 + 12] = 2;
        REQUIRE(first_error(file_of(c)) == issue::kDictPresence);
    }
    SECTION("5012 on channel V's record") {
        std::vector<RawChunk> c = chunks;
        c[0].payload[64 + 32 + 12] = 7;
        const std::vector<uint8_t> f = file_of(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kJointRank);
        REQUIRE(off == int64_t(payload_offset(f, 0) + 64 + 32 + 12));
    }
    SECTION("5006: a nonzero META offset 56 (reserved again)") {
        std::vector<RawChunk> c = chunks;
        c[0].payload[56] = 4;
        const std::vector<uint8_t> f = file_of(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kMetaReserved);
        REQUIRE(off == int64_t(payload_offset(f, 0) + 56));
    }
    SECTION("8006: a location 36 on Y (joint) is out of range; the same on U is not") {
        std::vector<RawChunk> c = chunks;
        size_t l = 0;
        while (!(c[l].type == lay::kLOCS && c[l].channel == 0 && c[l].payload.size() >= 3)) ++l;
        c[l].payload[0] = 36;
        c[l].payload[1] = 0;
        c[l].payload[2] = 0;
        REQUIRE(first_error(file_of(c)) == issue::kLocationRange);
    }
}

TEST_CASE("mixed kinds: ensemble files and their identity and external references and 7008 per channel") {
    const std::string dir = test::temp_dir("joint_mixed_ext");
    const Material m = mixed_material(27);
    const EnsembleSet es = test::ensemble_of(m);
    write_ensemble(dir + "/ens.btfz", es);
    {
        auto er = Reader::open_file(dir + "/ens.btfz");
        REQUIRE(er->header().minor == lay::kVersionMinorJoint);
        const EnsembleSet back = er->ensemble();
        for (size_t c = 0; c < 3; ++c) {
            REQUIRE(back.channels[c].ensemble.joint_rank == (c == 0 ? 4u : 0u));
            for (int j = 0; j < 4; ++j) REQUIRE(back.channels[c].ensemble.mode[j] == m.channels[c].ensemble.mode[j]);
        }
        WriteOptions raw;
        raw.compress = false;
        const std::vector<uint8_t> plain = write_ensemble_memory(es, raw);
        const ChunkInfo& emet = Reader::open_memory(plain.data(), plain.size())->chunks()[0];
        REQUIRE(test::u32_at(plain, emet.offset + 24) == 0);  // reserved again
        REQUIRE(test::u32_at(plain, emet.offset + 32 + 12) == 4);
        REQUIRE(test::u32_at(plain, emet.offset + 48 + 12) == 0);
        REQUIRE(Reader::open_memory(plain.data(), plain.size())->ensemble_hash() == er->ensemble_hash());
        const std::string text = info_text(dir + "/ens.btfz");
        REQUIRE(text.find("dictionary kind: mixed per channel: Y joint rank 4, U separable, V separable") != std::string::npos);
    }
    WriteOptions o = test::small_joint_options(StreamEncoding::Layered, true);
    o.external_ensemble = dir + "/ens.btfz";
    Material bare = m;  // the kinds come from the ensemble file, channel by name
    for (auto& ch : bare.channels) ch.ensemble = Ensemble{};
    write_material(dir + "/mat.btfz", bare, o);
    REQUIRE(validate_file(dir + "/mat.btfz").valid());
    require_same(m, read_material(dir + "/mat.btfz"));
    // 7008: U's record says joint rank 2 while the ensemble's U is separable.
    WriteOptions p = test::small_joint_options(StreamEncoding::Plain, false);
    p.external_ensemble = dir + "/ens.btfz";
    std::vector<RawChunk> c = material_chunks(bare, p);
    REQUIRE(first_error(file_of(c), nullptr, dir) == 0);
    c[0].payload[64 + 16 + 12] = 2;
    const std::vector<uint8_t> f = file_of(c);
    const ValidationResult v = validate_memory(f.data(), f.size(), {}, dir);
    bool mismatch = false;
    for (const auto& msg : v.messages) mismatch |= msg.id == issue::kEnsembleMismatch && msg.message.find("channel U") != std::string::npos;
    REQUIRE(mismatch);
}

TEST_CASE("mixed kinds: the evaluator equals the direct sums channel by channel and the C API reports each channel") {
    const Material sep = test::random_material(test::small_joint_params(), 29);
    Material joint = sep;
    test::make_joint(joint, 5, 30);
    Material m = sep;  // Y joint (rank 5), U and V separable
    m.channels[0] = joint.channels[0];
    const Evaluator ev(m), evs(sep), evj(joint);
    for (uint32_t y = 0; y < m.height; ++y)
        for (uint32_t x = 0; x < m.width; ++x)
            for (uint32_t l = 0; l < 3; ++l)
                for (uint32_t v = 0; v < 2; ++v) {
                    REQUIRE(double(ev.value(0, x, y, l, v)) == Approx(test::joint_direct_sum(m, 0, x, y, l, v)).epsilon(1e-5).margin(1e-5));
                    REQUIRE(ev.value(0, x, y, l, v) == evj.value(0, x, y, l, v));
                    REQUIRE(ev.value(1, x, y, l, v) == evs.value(1, x, y, l, v));
                    REQUIRE(ev.value(2, x, y, l, v) == evs.value(2, x, y, l, v));
                }
    const std::vector<uint8_t> bytes = write_material_memory(m, test::small_joint_options(StreamEncoding::Layered, false));
    btfz_file* f = nullptr;
    REQUIRE(btfz_open_memory(bytes.data(), bytes.size(), nullptr, &f) == BTFZ_OK);
    const uint32_t want[3] = {5, 0, 0};
    for (uint32_t c = 0; c < 3; ++c) {
        uint32_t r = 99;
        REQUIRE(btfz_get_joint_rank(f, c, &r) == BTFZ_OK);
        REQUIRE(r == want[c]);
        const uint16_t* d;
        uint64_t n;
        REQUIRE(btfz_get_dictionary(f, c, &d, &n) == BTFZ_OK);
        REQUIRE(n == m.channels[c].ensemble.element_count());
    }
    uint32_t r;
    REQUIRE(btfz_get_joint_rank(f, 3, &r) == BTFZ_ERROR_ARGUMENT);
    for (uint32_t q = 0; q < 200; ++q) {
        const uint32_t x = q % 9, y = (q * 7) % 7, l = q % 3, v = q % 2;
        float a[3], b[3];
        REQUIRE(btfz_eval_sampled(f, x, y, l, v, a) == BTFZ_OK);
        ev.rgb(x, y, l, v, b);
        for (int k = 0; k < 3; ++k) REQUIRE(a[k] == b[k]);
    }
    const uint32_t* words;
    uint64_t count;
    REQUIRE(btfz_get_gpu_words(f, &words, &count) == BTFZ_OK);
    const std::vector<uint32_t> w(words, words + count);
    REQUIRE(w == pack_gpu_material(m));
    for (uint32_t c = 0; c < 3; ++c) REQUIRE(w[kGpuChannelBase + BTFZ_GPU_CHANNEL_STRIDE * c + kChJointRank] == want[c]);
    btfz_close(f);
}

TEST_CASE("mixed kinds: the storage formula per channel by its own kind") {
    const Shape s{3, 3, 3, 2};
    // Y joint r = 4: 2 * 2 (9 + 9 + 24) = 168; U, V separable: 2 * 2 (9 + 9 + 9 + 4) = 124 each; streams 8 P tau-ish.
    const uint64_t mixed = storage_formula_bytes(9, s, 2, {6, 6, 6}, std::vector<uint32_t>{4, 0, 0});
    const uint64_t sep = storage_formula_bytes(9, s, 2, {6, 6, 6});
    REQUIRE(mixed == sep - 124 + 168);
    REQUIRE(storage_formula_bytes(9, s, 2, {6, 6, 6}, std::vector<uint32_t>{4, 4, 4}) == storage_formula_bytes(9, s, 2, {6, 6, 6}, 4u));
    REQUIRE_THROWS_AS(storage_formula_bytes(9, s, 2, {6, 6, 6}, std::vector<uint32_t>{4, 0}), std::invalid_argument);
}
