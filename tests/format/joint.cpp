// Joint angular dictionaries in the container (spec section 6.9, version 1.2): write -> read round
// trips (embedded and external, plain and layered streams), the 1.2 fields and chunk, separable files
// unchanged, and each new check found with its id and position.
#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>
#include <random>

#include "../format/src/orthonormal_check.hpp"
#include "btfz/container.hpp"
#include "btfz/info.hpp"
#include "btfz/layout.hpp"
#include "btfz/reader.hpp"
#include "btfz/stream_writer.hpp"
#include "btfz/validate.hpp"
#include "joint_support.hpp"

using namespace btfz;
namespace lay = btfz::layout;
using btfz::test::index_of;
using btfz::test::payload_offset;

namespace {

void require_same_ensemble(const Ensemble& a, const Ensemble& b) {
    REQUIRE(a.K == b.K);
    REQUIRE(a.shape == b.shape);
    REQUIRE(a.joint_rank == b.joint_rank);
    for (int j = 0; j < 4; ++j) REQUIRE(a.mode[j] == b.mode[j]);
}

void require_same(const Material& a, const Material& b) {
    REQUIRE(a.width == b.width);
    REQUIRE(a.height == b.height);
    REQUIRE(a.m1 == b.m1);
    REQUIRE(a.m2 == b.m2);
    REQUIRE(a.K == b.K);
    REQUIRE(a.lights.size() == b.lights.size());
    REQUIRE(a.views.size() == b.views.size());
    REQUIRE(a.pre.mean == b.pre.mean);
    REQUIRE(a.pre.stddev == b.pre.stddev);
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
        require_same_ensemble(x.ensemble, y.ensemble);
    }
}

// Spec 6.9's layout, independently of the writer: mode 1, mode 2, then the joint mode, fp16.
std::vector<uint8_t> dicj_bytes(const Ensemble& e) {
    std::vector<uint8_t> b;
    for (int j = 0; j < 3; ++j)
        for (float v : e.mode[j]) {
            const uint16_t h = float_to_half(v);
            b.push_back(uint8_t(h));
            b.push_back(uint8_t(h >> 8));
        }
    return b;
}

const ChunkInfo& chunk_named(const Reader& r, const char* type, int channel = -1) {
    for (const auto& c : r.chunks())
        if (c.type_name() == type && (channel < 0 || c.channel == channel)) return c;
    FAIL("no chunk " << type);
    return r.chunks()[0];
}

using test::first_error;
bool reports(const ValidationResult& r, int id) {
    for (const auto& m : r.messages)
        if (m.id == id) return true;
    return false;
}
}  // namespace

TEST_CASE("joint: random materials round-trip through memory, plain and layered, 1 to 3 channels") {
    std::mt19937 pick(2024);
    const char* channel_sets[] = {"Y", "UV", "YUV", "RGB", "V"};
    for (int trial = 0; trial < 24; ++trial) {
        test::Params p;
        p.width = 1 + pick() % 17;
        p.height = 1 + pick() % 13;
        p.m1 = 1 + pick() % 5;
        p.m2 = 1 + pick() % 4;
        p.nL = 1 + pick() % 5;
        p.nV = 1 + pick() % 4;
        p.K = 1 + pick() % 4;
        p.channels = channel_sets[trial % 5];
        p.tau = 1 + pick() % 20;
        p.normalize = trial % 3 != 0;
        p.full = trial % 4 == 0;
        const uint32_t A = p.nL * p.nV;
        const uint32_t r = trial % 6 == 0 ? A : 1 + pick() % A;  // undercomplete, and r = A
        const Material m = test::random_joint_material(p, r, 100 + uint32_t(trial));
        for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered})
            for (bool z : {false, true}) {
                INFO("trial " << trial << " r " << r << " layered " << (s == StreamEncoding::Layered) << " zstd " << z);
                WriteOptions o = test::small_joint_options(s, z);
                o.tile_patches_x = 1 + pick() % 3;
                o.tile_patches_y = 1 + pick() % 3;
                const std::vector<uint8_t> f = write_material_memory(m, o);
                REQUIRE(test::minor_of(f) == lay::kVersionMinorJoint);  // 1.2, layered or not
                REQUIRE(validate_memory(f.data(), f.size()).valid());
                const Material back = read_material_memory(f.data(), f.size());
                require_same(m, back);
                REQUIRE(back.channels[0].ensemble.mode[3].empty());
                // The same bytes tile by tile through the stream writer.
                std::vector<uint8_t> g;
                Material head = m;
                for (auto& ch : head.channels) ch.membership.clear(), ch.counts.clear(), ch.locations.clear(), ch.values.clear();
                MaterialStreamWriter w(g, head, o);
                for (uint32_t t = 0; t < w.tile_count(); ++t) {
                    const std::vector<uint32_t> patches = w.tile_patches(t);
                    std::vector<TileData> tile(m.channels.size());
                    for (size_t c = 0; c < m.channels.size(); ++c) {
                        const SparseChannel& ch = m.channels[c];
                        std::vector<uint64_t> first(ch.counts.size() + 1, 0);
                        for (size_t q = 0; q < ch.counts.size(); ++q) first[q + 1] = first[q] + ch.counts[q];
                        for (uint32_t q : patches) {
                            tile[c].membership.push_back(ch.membership[q]);
                            tile[c].counts.push_back(ch.counts[q]);
                            for (uint64_t i = first[q]; i < first[q + 1]; ++i) {
                                tile[c].locations.push_back(ch.locations[i]);
                                tile[c].values.push_back(ch.values[i]);
                            }
                        }
                    }
                    w.add_tile(t, tile);
                }
                w.finish();
                REQUIRE(g == f);
            }
    }
}

TEST_CASE("joint: META joint_rank, DICJ layout and size, info's kind and formula") {
    const Material m = test::random_joint_material(test::small_joint_params(), 4, 7);
    const std::vector<uint8_t> f = write_material_memory(m, test::small_joint_options(StreamEncoding::Plain, false));
    auto r = Reader::open_memory(f.data(), f.size());
    const ChunkInfo& meta = chunk_named(*r, "META");
    // Spec 6.9: each channel record's u32 at offset 12; META offsets 56 and 60 stay reserved.
    for (uint32_t c = 0; c < 3; ++c) REQUIRE(test::u32_at(f, meta.offset + 64 + 16 * c + lay::channel::joint_rank) == 4);
    REQUIRE(test::u32_at(f, meta.offset + lay::meta::reserved0) == 0);
    REQUIRE(test::u32_at(f, meta.offset + lay::meta::reserved) == 0);
    size_t dicts = 0;
    for (const auto& c : r->chunks()) {
        REQUIRE(c.type_name() != "DICT");
        if (c.type_name() != "DICJ") continue;
        ++dicts;
        // 2 K (m1^2 + m2^2 + nL nV r) = 2 * 2 * (9 + 9 + 6 * 4) = 168 bytes.
        REQUIRE(c.uncompressed_bytes == 168);
        REQUIRE(c.tile == lay::kNoTile);
        const std::vector<uint8_t> payload(f.begin() + long(c.offset), f.begin() + long(c.offset + c.stored_bytes));
        REQUIRE(payload == dicj_bytes(m.channels[c.channel].ensemble));
    }
    REQUIRE(dicts == 3);
    // J(k)[row j, atom a] = block3[k A r + a A + j]: the writer keeps model.hpp's order.
    const Ensemble& e = r->material().channels[1].ensemble;
    REQUIRE(e.joint_rank == 4);
    REQUIRE(e.at(2, 1, 5, 3) == m.channels[1].ensemble.mode[2][1 * 6 * 4 + 3 * 6 + 5]);

    const StorageTerms t = storage_formula_channel(m.patch_count(), m.shape(), m.K, m.channels[0].tau, 4);
    REQUIRE(t.dictionary == 168);
    REQUIRE(storage_formula_channel(m.patch_count(), m.shape(), m.K, m.channels[0].tau).dictionary == 2 * 2 * (9 + 9 + 9 + 4));
    const std::string text = info_text_memory(f.data(), f.size());
    REQUIRE(text.find("btfz 1.2 material") != std::string::npos);
    REQUIRE(text.find("dictionary kind: joint, rank 4 over nL x nV = 6 (light, view) pairs\n") != std::string::npos);
    REQUIRE(text.find("         dictionary             168           168           168\n") != std::string::npos);
    const std::string json = info_json_memory(f.data(), f.size());
    REQUIRE(json.find("\"dictionary_kind\": \"joint\", \"joint_rank\": 4,") != std::string::npos);
    REQUIRE(json.find("\"dictionary_bytes\": 504,") != std::string::npos);  // 3 channels x 168
}

TEST_CASE("joint: separable files keep minor 0 or 1, zero reserved fields, DICT, and kind separable") {
    const Material m = test::random_material(test::small_joint_params(), 7);
    for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
        const std::vector<uint8_t> f = write_material_memory(m, test::small_joint_options(s, false));
        REQUIRE(test::minor_of(f) == (s == StreamEncoding::Layered ? 1 : 0));
        auto r = Reader::open_memory(f.data(), f.size());
        const ChunkInfo& meta = chunk_named(*r, "META");
        REQUIRE(test::u32_at(f, meta.offset + 56) == 0);
        REQUIRE(test::u32_at(f, meta.offset + 60) == 0);
        for (const auto& c : r->chunks()) REQUIRE(c.type_name() != "DICJ");
        REQUIRE(r->material().channels[0].ensemble.joint_rank == 0);
        REQUIRE(info_text_memory(f.data(), f.size()).find("dictionary kind: separable\n") != std::string::npos);
        REQUIRE(info_json_memory(f.data(), f.size()).find("\"dictionary_kind\": \"separable\", \"joint_rank\": 0,") != std::string::npos);
    }
    WriteOptions raw;
    raw.compress = false;
    const std::vector<uint8_t> e = write_ensemble_memory(test::ensemble_of(m), raw);
    REQUIRE(test::minor_of(e) == 0);
    REQUIRE(test::u32_at(e, Reader::open_memory(e.data(), e.size())->chunks()[0].offset + 24) == 0);
}

TEST_CASE("joint: ensemble files and external references round-trip, plain and layered") {
    const std::string dir = test::temp_dir("joint_external");
    std::mt19937 pick(77);
    for (int trial = 0; trial < 6; ++trial) {
        test::Params p = test::small_joint_params();
        p.channels = trial % 3 == 0 ? "Y" : trial % 3 == 1 ? "YU" : "YUV";
        p.nL = 1 + pick() % 4;
        p.nV = 1 + pick() % 3;
        const uint32_t r = 1 + pick() % (p.nL * p.nV);
        const Material m = test::random_joint_material(p, r, 300 + uint32_t(trial));
        const std::string ens = dir + "/ens" + std::to_string(trial) + ".btfz";
        write_ensemble(ens, test::ensemble_of(m));
        const EnsembleSet back = read_ensemble(ens);
        REQUIRE(back.channels.size() == m.channels.size());
        for (size_t c = 0; c < m.channels.size(); ++c) require_same_ensemble(back.channels[c].ensemble, m.channels[c].ensemble);
        {
            auto er = Reader::open_file(ens);
            REQUIRE(er->header().minor == lay::kVersionMinorJoint);
            REQUIRE(chunk_named(*er, "DICJ", 0).uncompressed_bytes == 2ull * m.K * (9 + 9 + uint64_t(p.nL) * p.nV * r));
            // Identity (spec 7.3): SHA-256 of EMET then the DICJ payloads, whatever the compression.
            WriteOptions raw;
            raw.compress = false;
            const std::vector<uint8_t> plain = write_ensemble_memory(test::ensemble_of(m), raw);
            REQUIRE(Reader::open_memory(plain.data(), plain.size())->ensemble_hash() == er->ensemble_hash());
        }
        for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
            WriteOptions o = test::small_joint_options(s, trial % 2 == 0);
            o.external_ensemble = ens;
            Material bare = m;  // the writer takes the kind from the ensemble file
            for (auto& ch : bare.channels) ch.ensemble = Ensemble{};
            const std::string path = dir + "/mat" + std::to_string(trial) + (s == StreamEncoding::Layered ? "l" : "p") + ".btfz";
            write_material(path, bare, o);
            auto mr = Reader::open_file(path);
            REQUIRE(mr->header().minor == lay::kVersionMinorJoint);
            REQUIRE(mr->material().channels[0].ensemble.joint_rank == r);
            REQUIRE(validate_file(path).valid());
            require_same(m, read_material(path));
        }
    }
}

TEST_CASE("joint: the writer refuses what the spec forbids") {
    const Material m = test::random_joint_material(test::small_joint_params(), 4, 9);
    const WriteOptions o = test::small_joint_options(StreamEncoding::Layered, false);
    std::mt19937 rng(1);
    Material bad = m;
    bad.channels[1].ensemble.joint_rank = 7;  // > nL nV = 6, one channel only
    REQUIRE_THROWS_WITH(write_material_memory(bad, o), Catch::Contains("exceeds nL*nV"));
    bad = m;
    bad.channels[0].ensemble.mode[3].push_back(1.f);
    REQUIRE_THROWS_WITH(write_material_memory(bad, o), Catch::Contains("mode 4 has the wrong size"));
    bad = m;
    for (uint32_t& l : bad.channels[2].locations) l = 36;  // m1 m2 r = 36 <= l < m1 m2 nL nV = 54
    if (!bad.channels[2].locations.empty()) REQUIRE_THROWS_WITH(write_material_memory(bad, o), Catch::Contains("m1*m2*r"));
    bad = m;
    bad.channels[0].tau = 37;
    REQUIRE_THROWS_WITH(write_material_memory(bad, o), Catch::Contains("m1*m2*r"));
    // The stream writer checks each tile against the joint core too.
    Material head = m;
    std::vector<uint8_t> out;
    MaterialStreamWriter w(out, head, o);
    std::vector<TileData> tile(m.channels.size());
    for (auto& d : tile) {
        d.membership.assign(w.tile_patch_count(0), 0);
        d.counts.assign(w.tile_patch_count(0), 0);
        d.counts[0] = 1;
        d.locations = {36};
        d.values = {float_to_half(1.f)};
    }
    REQUIRE_THROWS_WITH(w.add_tile(0, tile), Catch::Contains("not < m1*m2*r = 36"));
    // Ensembles (channels of different kinds are fine: joint_mixed.cpp).
    EnsembleSet e = test::ensemble_of(m);
    e.channels[1].tau = 37;  // > m1 m2 r = 36: the reader would refuse EMET (5005)
    REQUIRE_THROWS_WITH(write_ensemble_memory(e), Catch::Contains("m1*m2*r"));
}

TEST_CASE("joint: each new check is found with its id and position") {
    const Material m = test::random_joint_material(test::small_joint_params(), 4, 11);
    const std::vector<RawChunk> chunks = material_chunks(m, test::small_joint_options(StreamEncoding::Plain, false));
    auto file = [&](const std::vector<RawChunk>& c, uint16_t minor = lay::kVersionMinorJoint) {
        return assemble(c, AssembleOptions{lay::kKindMaterial, minor, false, 0});
    };
    const std::vector<uint8_t> good = file(chunks);
    REQUIRE(first_error(good) == 0);
    const size_t meta = index_of(chunks, lay::kMETA);

    SECTION("5012: joint_rank > nL nV, fatal, at offset 12 of META's channel record") {
        std::vector<RawChunk> c = chunks;
        c[meta].payload[64 + 16 + 12] = 7;  // channel 1
        const std::vector<uint8_t> f = file(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kJointRank);
        REQUIRE(off == int64_t(payload_offset(f, meta) + 64 + 16 + 12));
        REQUIRE(validate_memory(f.data(), f.size()).messages.back().severity == Severity::Fatal);
        try {
            read_material_memory(f.data(), f.size());
            FAIL();
        } catch (const FormatError& e) {
            REQUIRE(e.issue_id == issue::kJointRank);
            REQUIRE(e.offset == payload_offset(f, meta) + 64 + 16 + 12);
        }
    }
    SECTION("5005: tau > m1 m2 r though <= m1 m2 nL nV") {
        std::vector<RawChunk> c = chunks;
        c[meta].payload[64 + 16 + 4] = 37;  // channel 1's tau
        const std::vector<uint8_t> f = file(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kMetaTau);
        REQUIRE(off == int64_t(payload_offset(f, meta) + 64 + 16 + 4));
    }
    SECTION("2010 and 5006: a joint file written as 1.1") {
        const std::vector<uint8_t> f = file(chunks, lay::kVersionMinorLayered);
        const ValidationResult v = validate_memory(f.data(), f.size());
        REQUIRE(reports(v, issue::kMinorTooOld));
        REQUIRE(reports(v, issue::kMetaReserved));
        // 2010 first, from the index (a stopping reader reports it), at the DICJ entry; then channel
        // 0's record offset 12 (reserved below 1.2).
        REQUIRE(v.messages[0].id == issue::kMinorTooOld);
        REQUIRE(v.messages[0].offset == int64_t(64 + 40 * index_of(chunks, lay::kDICJ)));
        REQUIRE(v.messages[1].id == issue::kMetaReserved);
        REQUIRE(v.messages[1].offset == int64_t(payload_offset(f, meta) + 64 + 12));
        try {
            read_material_memory(f.data(), f.size());
            FAIL();
        } catch (const FormatError& e) {
            REQUIRE(e.issue_id == issue::kMinorTooOld);
        }
    }
    SECTION("7001: DICT in a joint file, DICJ in a separable one") {
        std::vector<RawChunk> c = chunks;
        c[index_of(c, lay::kDICJ, 2)].type = lay::kDICT;
        const std::vector<uint8_t> f = file(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kDictPresence);
        REQUIRE(off == int64_t(64 + 40 * index_of(c, lay::kDICT)));
        std::vector<RawChunk> s = chunks;
        for (int ch = 0; ch < 3; ++ch) s[meta].payload[64 + 16 * ch + 12] = 0;  // every channel separable
        REQUIRE(first_error(file(s)) == issue::kDictPresence);
    }
    SECTION("7002: DICJ of the separable size") {
        std::vector<RawChunk> c = chunks;
        const size_t d = index_of(c, lay::kDICJ, 1);
        c[d].payload.resize(2 * 2 * (9 + 9 + 9 + 4));
        const std::vector<uint8_t> f = file(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kDictSize);
        REQUIRE(off == int64_t(64 + 40 * d + 32));
    }
    SECTION("7003 and 7004 in the joint mode") {
        std::vector<RawChunk> c = chunks;
        const size_t d = index_of(c, lay::kDICJ, 0);
        const size_t joint_mode = 2 * 2 * (9 + 9);  // byte 72
        c[d].payload[joint_mode] = 0x00;
        c[d].payload[joint_mode + 1] = 0x40;  // 2.0: columns no longer unit length
        const std::vector<uint8_t> f = file(c);
        const ValidationResult v = validate_memory(f.data(), f.size());
        REQUIRE(v.valid());
        REQUIRE(reports(v, issue::kDictOrthonormal));
        c[d].payload[joint_mode + 1] = 0x7E;  // NaN
        const std::vector<uint8_t> g = file(c);
        int64_t off = 0;
        REQUIRE(first_error(g, &off) == issue::kDictValues);
        REQUIRE(off == int64_t(payload_offset(g, d) + joint_mode));
    }
    SECTION("8006: location m1 m2 r in LOCS and in LAYL") {
        std::vector<RawChunk> c = chunks;
        size_t l = 0;
        while (!(c[l].type == lay::kLOCS && c[l].payload.size() >= 6)) ++l;
        c[l].payload[3] = 36;  // the second coefficient of the tile
        c[l].payload[4] = 0;
        c[l].payload[5] = 0;
        const std::vector<uint8_t> f = file(c);
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kLocationRange);
        REQUIRE(off == int64_t(payload_offset(f, l) + 3));

        std::vector<RawChunk> y = material_chunks(m, test::small_joint_options(StreamEncoding::Layered, false));
        size_t k = 0;
        while (!(y[k].type == lay::kLAYL && y[k].payload.size() >= 3)) ++k;
        const size_t N = y[k].payload.size() / 3;
        y[k].payload[0] = 36;  // element 0 is the first of its layer: its delta is its location
        y[k].payload[N] = 0;
        y[k].payload[2 * N] = 0;
        const std::vector<uint8_t> g = file(y);
        REQUIRE(first_error(g, &off) == issue::kLocationRange);
        REQUIRE(off == int64_t(payload_offset(g, k)));
    }
    SECTION("7008: the referenced ensemble has another joint rank") {
        const std::string dir = test::temp_dir("joint_7008");
        write_ensemble(dir + "/ens.btfz", test::ensemble_of(m));
        WriteOptions o = test::small_joint_options(StreamEncoding::Plain, false);
        o.external_ensemble = dir + "/ens.btfz";
        std::vector<RawChunk> c = material_chunks(m, o);
        REQUIRE(first_error(file(c), nullptr, dir) == 0);
        c[index_of(c, lay::kMETA)].payload[64 + 12] = 5;  // channel 0's record
        const std::vector<uint8_t> f = file(c);
        const ValidationResult v = validate_memory(f.data(), f.size(), {}, dir);
        REQUIRE(reports(v, issue::kEnsembleMismatch));
        // A separable ensemble of the same shape named by a joint material.
        write_ensemble(dir + "/sep.btfz", test::ensemble_of(test::random_material(test::small_joint_params(), 11)));
        o.external_ensemble = dir + "/sep.btfz";
        Material bare = m;
        for (auto& ch : bare.channels) ch.ensemble = Ensemble{};
        std::vector<RawChunk> s = material_chunks(bare, o);  // separable (from the file): locations < 54 are fine
        s[index_of(s, lay::kMETA)].payload[64 + 12] = 4;
        const std::vector<uint8_t> g = file(s);
        REQUIRE(reports(validate_memory(g.data(), g.size(), {}, dir), issue::kEnsembleMismatch));
    }
    SECTION("5012 in EMET, at offset 12 of channel 0's record") {
        std::vector<RawChunk> e = ensemble_chunks(test::ensemble_of(m));
        e[0].payload[32 + 12] = 9;
        const std::vector<uint8_t> f = assemble(e, AssembleOptions{lay::kKindEnsemble, lay::kVersionMinorJoint, false, 0});
        int64_t off = 0;
        REQUIRE(first_error(f, &off) == issue::kJointRank);
        REQUIRE(off == int64_t(payload_offset(f, 0) + 32 + 12));
    }
}

TEST_CASE("joint: a 1.2 file is read by this reader without warning 2004, and a minor newer than the reader's warns") {
    const Material m = test::random_joint_material(test::small_joint_params(), 2, 5);
    const std::vector<RawChunk> c = material_chunks(m, test::small_joint_options(StreamEncoding::Plain, false));
    const std::vector<uint8_t> f = assemble(c, AssembleOptions{lay::kKindMaterial, 2, false, 0});
    REQUIRE(validate_memory(f.data(), f.size()).messages.empty());
    const std::vector<uint8_t> g = assemble(c, AssembleOptions{lay::kKindMaterial, lay::kReaderMinor + 1, false, 0});
    const ValidationResult v = validate_memory(g.data(), g.size());
    REQUIRE(v.valid());
    REQUIRE(v.messages.size() == 1);
    REQUIRE(v.messages[0].id == issue::kNewerMinor);
    require_same(m, read_material_memory(g.data(), g.size()));  // the channel joint_rank still read
}

TEST_CASE("joint: 7004's check of a large mode is bounded and still finds broken columns") {
    // n rows, a atoms: columns e_(p(c)), distinct unit vectors, are exactly orthonormal.
    const uint64_t n = 4000, a = 300;  // 4000 x 300 x 299 / 2 = 1.8e8 products: above 2^26
    std::vector<float> U(n * a, 0.0f);
    for (uint64_t c = 0; c < a; ++c) U[c * n + (c * 13) % n] = 1.0f;
    CHECK(detail::orthonormality_error(U.data(), n, a) == 0.0);
    SECTION("a column of norm 1.1 is found (diagonals are all checked)") {
        U[250 * n + (250 * 13) % n] = 1.1f;
        CHECK(detail::orthonormality_error(U.data(), n, a) == Approx(0.21).margin(1e-6));
    }
    SECTION("two neighbouring columns that overlap are found") {
        U[101 * n + (100 * 13) % n] = 0.05f;  // column 101 leans on column 100's row
        CHECK(detail::orthonormality_error(U.data(), n, a) >= 0.05 - 1e-7);
    }
    SECTION("an error spread over every column is found") {
        for (uint64_t c = 0; c < a; ++c) U[c * n + 3999] += 0.2f;  // row 3999 unused by the e_(p(c))
        CHECK(detail::orthonormality_error(U.data(), n, a) >= 0.04 - 1e-6);
    }
    SECTION("the full and sampled checks agree on a small mode, and the sample is a subset") {
        std::mt19937_64 rng(5);
        std::normal_distribution<float> g(0.0f, 1e-3f);
        std::vector<float> V(64 * 40);
        for (uint64_t c = 0; c < 40; ++c)
            for (uint64_t r = 0; r < 64; ++r) V[c * 64 + r] = (r == c ? 1.0f : 0.0f) + g(rng);
        const double full = detail::orthonormality_error(V.data(), 64, 40);
        const double sampled = detail::orthonormality_error(V.data(), 64, 40, 64 * 100);
        CHECK(full > 0);
        CHECK(sampled <= full);
        CHECK(sampled > 0);
        CHECK(detail::orthonormality_error(V.data(), 64, 40, 64 * 40 * 39 / 2) == full);  // at the bound: all
    }
}
