// Write then read random materials: the model comes back exactly (dictionaries as fp16).
#include <catch2/catch.hpp>

#include <filesystem>

#include "btfz/reader.hpp"
#include "btfz/validate.hpp"
#include "support.hpp"

using namespace btfz;

namespace {
void require_equal(const Material& a, const Material& b) {
    REQUIRE(a.width == b.width);
    REQUIRE(a.height == b.height);
    REQUIRE(a.m1 == b.m1);
    REQUIRE(a.m2 == b.m2);
    REQUIRE(a.K == b.K);
    REQUIRE(a.lights.size() == b.lights.size());
    REQUIRE(a.views.size() == b.views.size());
    for (size_t i = 0; i < a.lights.size(); ++i) {
        REQUIRE(a.lights[i].theta == b.lights[i].theta);
        REQUIRE(a.lights[i].phi == b.lights[i].phi);
    }
    REQUIRE(a.pre.log == b.pre.log);
    REQUIRE(a.pre.yuv == b.pre.yuv);
    REQUIRE(a.pre.normalize == b.pre.normalize);
    REQUIRE(a.pre.log_epsilon == b.pre.log_epsilon);
    REQUIRE(a.pre.mean == b.pre.mean);
    REQUIRE(a.pre.stddev == b.pre.stddev);
    REQUIRE(a.writer == b.writer);
    REQUIRE(a.settings == b.settings);
    REQUIRE(a.channels.size() == b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        const SparseChannel& x = a.channels[c];
        const SparseChannel& y = b.channels[c];
        REQUIRE(x.name == y.name);
        REQUIRE(x.tau == y.tau);
        REQUIRE(x.epsilon == y.epsilon);
        REQUIRE(x.error_model == y.error_model);
        REQUIRE(x.encoded_with_fp16 == y.encoded_with_fp16);
        REQUIRE(x.membership == y.membership);
        REQUIRE(x.counts == y.counts);
        REQUIRE(x.locations == y.locations);
        REQUIRE(x.values == y.values);
        REQUIRE(x.ensemble.K == y.ensemble.K);
        REQUIRE(x.ensemble.shape == y.ensemble.shape);
        for (int j = 0; j < 4; ++j) REQUIRE(x.ensemble.mode[j] == y.ensemble.mode[j]);
    }
}
}  // namespace

TEST_CASE("round trip of random materials through memory, every tiling and compression setting") {
    const std::vector<test::Params> shapes = {
        {},                                                  // edge patches in x and y
        {40, 30, 10, 10, 3, 3, 2, "Y", 50, false, false},   // exact multiple, one channel, no normalisation
        {7, 5, 8, 8, 2, 2, 1, "UV", 5, true, true},         // one patch smaller than m1 x m2
        {33, 9, 2, 2, 6, 2, 4, "RGB", 20, true, false},
    };
    uint32_t seed = 1;
    for (const auto& p : shapes) {
        for (uint32_t tx : {1u, 3u, 8u}) {
            for (bool z : {false, true}) {
                for (StreamEncoding e : {StreamEncoding::Plain, StreamEncoding::Layered}) {
                    Material m = test::random_material(p, seed++);
                    m.channels[0].error_model = ErrorModel::Gram;
                    m.channels[0].encoded_with_fp16 = true;
                    if (p.channels == "RGB") m.pre.yuv = false;
                    WriteOptions o;
                    o.tile_patches_x = tx;
                    o.tile_patches_y = tx == 1 ? 2 : tx;
                    o.compress = z;
                    o.streams = e;
                    const std::vector<uint8_t> f = write_material_memory(m, o);
                    INFO("seed " << seed - 1 << " tile " << tx << " zstd " << z << " layered " << (e == StreamEncoding::Layered));
                    require_equal(m, read_material_memory(f.data(), f.size()));
                }
            }
        }
    }
}

TEST_CASE("writer orders coefficients by decreasing |value| within each patch") {
    Material m = test::random_material({}, 77);
    SparseChannel& ch = m.channels[0];
    size_t q = 0;
    for (uint16_t n : ch.counts) {
        std::reverse(ch.locations.begin() + q, ch.locations.begin() + q + n);
        std::reverse(ch.values.begin() + q, ch.values.begin() + q + n);
        q += n;
    }
    const auto f = write_material_memory(m);
    const Material r = read_material_memory(f.data(), f.size());
    q = 0;
    for (size_t p = 0; p < ch.counts.size(); ++p) {
        for (uint32_t i = 1; i < ch.counts[p]; ++i)
            REQUIRE((r.channels[0].values[q + i] & 0x7fff) <= (r.channels[0].values[q + i - 1] & 0x7fff));
        q += ch.counts[p];
    }
}

TEST_CASE("file, memory and callback readers agree, tiles on demand") {
    const Material m = test::random_material({}, 5);
    const std::string dir = test::temp_dir("readers");
    const std::string path = dir + "/m.btfz";
    WriteOptions o;
    o.tile_patches_x = 2;
    o.tile_patches_y = 3;
    write_material(path, m, o);
    REQUIRE(std::filesystem::exists(path));
    for (const auto& e : std::filesystem::directory_iterator(dir)) REQUIRE(e.path().filename() == "m.btfz");  // no temp left
    const auto f = write_material_memory(m, o);
    REQUIRE(std::filesystem::file_size(path) == f.size());
    auto r = Reader::open_callback([&](uint64_t off, void* dst, size_t n) {
        std::memcpy(dst, f.data() + off, n);
        return n;
    }, f.size());
    REQUIRE(r->tiles_x() == 3);  // 6 patches across, 2 per tile
    REQUIRE(r->tiles_y() == 2);  // 6 patches down, 3 per tile
    const TileData t = r->read_tile(1, 4);  // tile (1, 1)
    REQUIRE(t.patches == std::vector<uint32_t>{20, 21, 26, 27, 32, 33});
    for (size_t k = 0; k < t.patches.size(); ++k) {
        REQUIRE(t.membership[k] == m.channels[1].membership[t.patches[k]]);
        REQUIRE(t.counts[k] == m.channels[1].counts[t.patches[k]]);
    }
    const Material a = read_material(path), b = r->read_all();
    REQUIRE(a.channels[2].locations == b.channels[2].locations);
    REQUIRE(a.channels[2].values == m.channels[2].values);
}

TEST_CASE("atomic write: a failed write leaves nothing, a rewrite replaces the file") {
    const Material m = test::random_material({}, 9);
    const std::string dir = test::temp_dir("atomic");
    REQUIRE_THROWS_AS(write_material(dir + "/missing/x.btfz", m), IoError);
    REQUIRE(std::filesystem::is_empty(dir));
    write_material(dir + "/x.btfz", m);
    Material m2 = test::random_material({}, 10);
    write_material(dir + "/x.btfz", m2);
    REQUIRE(read_material(dir + "/x.btfz").channels[0].values == m2.channels[0].values);
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++n;
    REQUIRE(n == 1);
    // An invalid model is refused before anything is written.
    Material bad = m;
    bad.channels[0].membership[0] = uint8_t(m.K);
    REQUIRE_THROWS_AS(write_material(dir + "/bad.btfz", bad), std::invalid_argument);
    REQUIRE(!std::filesystem::exists(dir + "/bad.btfz"));
}

TEST_CASE("unknown skippable chunks survive a read and a rewrite unchanged") {
    Material m = test::random_material({}, 61);
    ExtraChunk note;
    note.type = {'n', 'o', 't', 'e'};
    note.channel = 1;
    note.tile = 7;
    note.payload = {1, 2, 3, 4, 5};
    ExtraChunk trai;
    trai.type = {'t', 'r', 'a', 'i'};
    trai.payload.assign(100, 'x');
    m.extra_chunks = {note, trai};
    const auto f = write_material_memory(m);
    const ValidationResult v = validate_memory(f.data(), f.size());
    REQUIRE(v.valid());
    REQUIRE(v.messages.size() == 1);
    REQUIRE(v.messages[0].id == issue::kUnknownSkippable);
    const Material r = read_material_memory(f.data(), f.size());
    REQUIRE(r.extra_chunks.size() == 2);
    REQUIRE(r.extra_chunks[0].type == note.type);
    REQUIRE(r.extra_chunks[0].channel == 1);
    REQUIRE(r.extra_chunks[0].tile == 7);
    REQUIRE(r.extra_chunks[0].payload == note.payload);
    REQUIRE(r.extra_chunks[1].payload == trai.payload);
    REQUIRE(write_material_memory(r) == f);  // byte-identical rewrite

    Material bad = m;
    bad.extra_chunks[0].type = {'N', 'O', 'T', 'E'};  // critical types cannot be passed through
    REQUIRE_THROWS_AS(write_material_memory(bad), std::invalid_argument);
}

TEST_CASE("streaming: a tile decodes as soon as its bytes have arrived") {
    // The writer's chunk order (spec 5.6) puts metadata first and then tile after tile, so a reader
    // fed through a callback can open the file and decode tile 0 with only a prefix received.
    const Material m = test::random_material({}, 71);
    WriteOptions o;
    o.tile_patches_x = o.tile_patches_y = 3;  // 6 x 6 patches: 4 tiles
    const std::vector<uint8_t> f = write_material_memory(m, o);
    auto full = Reader::open_memory(f.data(), f.size());
    uint64_t tile0_end = 0, tile1_start = f.size();
    for (const ChunkInfo& c : full->chunks()) {
        if (c.tile == 0) tile0_end = std::max(tile0_end, c.offset + c.stored_bytes);
        if (c.tile == 1) tile1_start = std::min(tile1_start, c.offset);
    }
    REQUIRE(tile0_end <= tile1_start);
    uint64_t received = tile0_end;  // bytes that have arrived so far
    auto r = Reader::open_callback([&](uint64_t off, void* dst, size_t n) -> size_t {
        if (off + n > received) return 0;  // not here yet
        std::memcpy(dst, f.data() + off, n);
        return n;
    }, f.size());
    const TileData t0 = r->read_tile(2, 0);
    REQUIRE(t0.patches.size() == 9);
    REQUIRE(t0.membership[4] == m.channels[2].membership[t0.patches[4]]);
    REQUIRE_THROWS_AS(r->read_tile(0, 1), IoError);
    received = f.size();
    REQUIRE(r->read_tile(0, 1).counts == full->read_tile(0, 1).counts);
}
