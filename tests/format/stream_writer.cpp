// MaterialStreamWriter (tile by tile, index and header last): the same bytes as write_material for
// the same material, every misuse refused with a message naming it, nothing left at the target
// when a write is abandoned.
#include <catch2/catch.hpp>
#include <zstd.h>

#include <csignal>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "../format/src/crc32c.hpp"
#include "btfz/container.hpp"
#include "btfz/reader.hpp"
#include "btfz/stream_writer.hpp"
#include "btfz/validate.hpp"
#include "support.hpp"

using namespace btfz;
namespace fs = std::filesystem;

namespace {
std::vector<uint8_t> file_bytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

size_t files_in(const std::string& dir) {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(dir)) (void)e, ++n;
    return n;
}

// The header of a material: its streams left empty, as a pipeline has it before encoding.
Material header_of(const Material& m) {
    Material h = m;
    for (SparseChannel& ch : h.channels) {
        ch.membership.clear();
        ch.counts.clear();
        ch.locations.clear();
        ch.values.clear();
    }
    return h;
}

// One tile of every channel, patches in tile order; `shuffle` permutes each patch's coefficients.
std::vector<TileData> tile_of(const Material& m, const WriteOptions& o, uint32_t t, std::mt19937* shuffle = nullptr) {
    const std::vector<uint32_t> patches = material_tile_patches(m, o, t);
    std::vector<TileData> out(m.channels.size());
    for (size_t c = 0; c < m.channels.size(); ++c) {
        const SparseChannel& ch = m.channels[c];
        std::vector<uint64_t> first(ch.counts.size() + 1, 0);
        for (size_t p = 0; p < ch.counts.size(); ++p) first[p + 1] = first[p] + ch.counts[p];
        TileData& d = out[c];
        d.tile = t;
        for (uint32_t p : patches) {
            d.membership.push_back(ch.membership[p]);
            d.counts.push_back(ch.counts[p]);
            std::vector<uint32_t> idx(ch.counts[p]);
            for (size_t i = 0; i < idx.size(); ++i) idx[i] = uint32_t(first[p] + i);
            if (shuffle) std::shuffle(idx.begin(), idx.end(), *shuffle);
            for (uint32_t i : idx) {
                d.locations.push_back(ch.locations[i]);
                d.values.push_back(ch.values[i]);
            }
        }
    }
    return out;
}

// Spec sections 2, 3, 5 written out once more, independently of the library's assembler: header,
// index at 64, payloads in list order at multiples of 64, zstd only where smaller, CRC-32C.
std::vector<uint8_t> reference_assemble(const std::vector<RawChunk>& chunks, uint16_t minor, bool compress, int level) {
    auto put = [](std::vector<uint8_t>& f, size_t at, uint64_t v, int n) {
        for (int i = 0; i < n; ++i) f[at + size_t(i)] = uint8_t(v >> (8 * i));
    };
    std::vector<std::vector<uint8_t>> stored;
    std::vector<bool> z;
    for (const RawChunk& c : chunks) {
        std::vector<uint8_t> s = c.payload;
        bool zz = false;
        if (compress && c.payload.size() >= 64) {
            std::vector<uint8_t> b(ZSTD_compressBound(c.payload.size()));
            const size_t n = ZSTD_compress(b.data(), b.size(), c.payload.data(), c.payload.size(), level);
            REQUIRE(!ZSTD_isError(n));
            if (n < c.payload.size()) { b.resize(n); s = b; zz = true; }
        }
        stored.push_back(s);
        z.push_back(zz);
    }
    std::vector<uint8_t> f(64 + 40 * chunks.size(), 0);
    for (size_t i = 0; i < chunks.size(); ++i) {
        f.resize((f.size() + 63) / 64 * 64, 0);
        const size_t e = 64 + 40 * i;
        put(f, e, chunks[i].type, 4);
        f[e + 4] = chunks[i].channel;
        f[e + 5] = z[i] ? 1 : 0;
        put(f, e + 8, chunks[i].tile, 4);
        put(f, e + 12, crc32c(stored[i].data(), stored[i].size()), 4);
        put(f, e + 16, f.size(), 8);
        put(f, e + 24, stored[i].size(), 8);
        put(f, e + 32, chunks[i].payload.size(), 8);
        f.insert(f.end(), stored[i].begin(), stored[i].end());
    }
    const uint8_t id[12] = {0xAB, 'B', 'T', 'F', 'Z', ' ', '1', 0xBB, 0x0D, 0x0A, 0x1A, 0x0A};
    std::memcpy(f.data(), id, 12);
    put(f, 12, 1, 2);
    put(f, 14, minor, 2);
    put(f, 16, 1, 4);
    put(f, 24, f.size(), 8);
    put(f, 32, 64, 8);
    put(f, 40, chunks.size(), 4);
    put(f, 44, crc32c(&f[64], 40 * chunks.size()), 4);
    put(f, 60, crc32c(f.data(), 60), 4);
    return f;
}

WriteOptions options(StreamEncoding s, uint32_t tx, uint32_t ty, bool z) {
    WriteOptions o;
    o.streams = s;
    o.tile_patches_x = tx;
    o.tile_patches_y = ty;
    o.compress = z;
    return o;
}
}  // namespace

TEST_CASE("stream writer: tile by tile gives write_material's bytes, plain and layered, every tiling") {
    const std::string dir = test::temp_dir("stream-writer");
    struct Tiles { uint32_t x, y; };
    int cases = 0;
    for (uint32_t seed = 1; seed <= 4; ++seed) {
        test::Params p;
        p.width = 17 + 9 * seed;   // 6..14 patches of 4 texels across, edge patches and edge tiles
        p.height = 10 + 4 * seed;
        p.tau = 5 + 3 * seed;
        p.channels = seed == 2 ? "Y" : seed == 3 ? "UV" : "YUV";
        p.normalize = seed != 3;
        Material m = test::random_material(p, 700 + seed);
        if (seed == 4) {
            ExtraChunk x;
            x.type = {'n', 'o', 't', 'e'};
            x.payload.assign(300, 9);
            m.extra_chunks.push_back(x);
        }
        const Material h = header_of(m);
        for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered})
            for (Tiles t : {Tiles{1, 1}, Tiles{3, 2}, Tiles{4, 4}, Tiles{5, 7}, Tiles{64, 64}})
                for (bool z : {true, false}) {
                    const WriteOptions o = options(s, t.x, t.y, z);
                    const std::vector<uint8_t> whole = write_material_memory(m, o);
                    const uint16_t minor = s == StreamEncoding::Layered ? 1 : 0;
                    REQUIRE(whole == reference_assemble(material_chunks(m, o), minor, z, o.zstd_level));

                    const std::string path = dir + "/m.btfz";
                    for (const auto& e : fs::directory_iterator(dir)) fs::remove(e.path());
                    {
                        MaterialStreamWriter w(path, h, o);
                        REQUIRE(w.tile_count() == material_tile_count(m, o));
                        REQUIRE(!fs::exists(path));  // only the temporary until finish
                        for (uint32_t k = 0; k < w.tile_count(); ++k) {
                            REQUIRE(w.next_tile() == k);
                            REQUIRE(w.tile_patches(k) == material_tile_patches(m, o, k));
                            w.add_tile(k, tile_of(m, o, k));
                        }
                        REQUIRE(!fs::exists(path));
                        w.finish();
                        REQUIRE(w.finished());
                        REQUIRE(w.bytes_written() == whole.size());
                    }
                    REQUIRE(file_bytes(path) == whole);
                    REQUIRE(files_in(dir) == 1);  // no temporary left

                    std::vector<uint8_t> mem;
                    MaterialStreamWriter wm(mem, h, o);
                    for (uint32_t k = 0; k < wm.tile_count(); ++k) wm.add_tile(k, tile_of(m, o, k));
                    wm.finish();
                    REQUIRE(mem == whole);
                    REQUIRE(wm.path().empty());

                    write_material(dir + "/w.btfz", m, o);
                    REQUIRE(file_bytes(dir + "/w.btfz") == whole);
                    ++cases;
                }
        // Read back: the same model, and the reader's tiles are the writer's.
        const WriteOptions o = options(StreamEncoding::Layered, 3, 2, true);
        MaterialStreamWriter w(dir + "/r.btfz", h, o);
        for (uint32_t k = 0; k < w.tile_count(); ++k) w.add_tile(k, tile_of(m, o, k));
        w.finish();
        const auto r = Reader::open_file(dir + "/r.btfz");
        REQUIRE(r->tile_count() == material_tile_count(m, o));
        for (uint32_t k = 0; k < r->tile_count(); ++k) REQUIRE(r->tile_patches(k) == material_tile_patches(m, o, k));
        const Material back = r->read_all();
        for (size_t c = 0; c < m.channels.size(); ++c) {
            REQUIRE(back.channels[c].membership == m.channels[c].membership);
            REQUIRE(back.channels[c].locations == m.channels[c].locations);
            REQUIRE(back.channels[c].values == m.channels[c].values);
        }
        REQUIRE(validate_file(dir + "/r.btfz").valid());
    }
    REQUIRE(cases == 4 * 2 * 5 * 2);
}

TEST_CASE("stream writer: a tile read back feeds add_tile, and layered output ignores the order within a patch") {
    const Material m = test::random_material({}, 31);  // 23 x 17 texels: 6 x 6 patches
    const WriteOptions o = options(StreamEncoding::Layered, 4, 4, true);  // 2 x 2 tiles, three of them edge tiles
    const std::vector<uint8_t> whole = write_material_memory(m, o);
    const auto r = Reader::open_memory(whole.data(), whole.size());
    std::mt19937 rng(5);
    std::vector<uint8_t> a, b;
    MaterialStreamWriter wa(a, r->material(), o), wb(b, header_of(m), o);
    REQUIRE(wa.tile_count() == 4);
    REQUIRE(wa.tile_patch_count(0) == 16);
    REQUIRE(wa.tile_patch_count(3) == 4);
    REQUIRE(wa.tile_patches(1) == std::vector<uint32_t>{4, 5, 10, 11, 16, 17, 22, 23});
    REQUIRE_THROWS_AS(wa.tile_patches(4), std::out_of_range);
    REQUIRE_THROWS_AS(wa.tile_patch_count(4), std::out_of_range);
    for (uint32_t t = 0; t < 4; ++t) {
        std::vector<TileData> from_reader;
        for (size_t c = 0; c < m.channels.size(); ++c) from_reader.push_back(r->read_tile(c, t));  // patches filled in
        wa.add_tile(t, from_reader);
        wb.add_tile(t, tile_of(m, o, t, &rng));
    }
    wa.finish();
    wb.finish();
    REQUIRE(a == whole);
    REQUIRE(b == whole);
}

TEST_CASE("stream writer: the tile helper follows spec 6.5") {
    const Material m = test::random_material({}, 3);  // 6 x 6 patches
    const WriteOptions o = options(StreamEncoding::Plain, 4, 4, true);
    REQUIRE(material_tile_count(m, o) == 4);
    REQUIRE(material_tile_patches(m, o, 0) == std::vector<uint32_t>{0, 1, 2, 3, 6, 7, 8, 9, 12, 13, 14, 15, 18, 19, 20, 21});
    REQUIRE(material_tile_patches(m, o, 2) == std::vector<uint32_t>{24, 25, 26, 27, 30, 31, 32, 33});
    REQUIRE(material_tile_patches(m, o, 3) == std::vector<uint32_t>{28, 29, 34, 35});
    REQUIRE_THROWS_AS(material_tile_patches(m, o, 4), std::out_of_range);
    REQUIRE(material_tile_count(m, options(StreamEncoding::Plain, 1, 1, true)) == 36);
    REQUIRE(material_tile_count(m, options(StreamEncoding::Plain, 100, 1, true)) == 6);
}

TEST_CASE("stream writer: misuse is refused with a message, and the writer goes on") {
    const Material m = test::random_material({}, 41);  // YUV, K 3, tau 12, 6 x 6 patches
    const WriteOptions o = options(StreamEncoding::Layered, 4, 4, true);
    const std::vector<uint8_t> whole = write_material_memory(m, o);
    const std::string dir = test::temp_dir("stream-writer-misuse");
    const std::string path = dir + "/m.btfz";
    MaterialStreamWriter w(path, header_of(m), o);
    auto message = [](const std::function<void()>& f) -> std::string {
        try {
            f();
        } catch (const std::exception& e) {
            return e.what();
        }
        return "";
    };
    using Catch::Matchers::Contains;

    REQUIRE_THROWS_AS(w.add_tile(1, tile_of(m, o, 1)), std::logic_error);
    CHECK_THAT(message([&] { w.add_tile(1, tile_of(m, o, 1)); }), Contains(path) && Contains("tile 1 given, tile 0 expected"));
    CHECK_THAT(message([&] { w.add_tile(4, tile_of(m, o, 0)); }), Contains("tile 4 does not exist"));
    CHECK_THAT(message([&] { w.finish(); }), Contains("tiles missing: 0 of 4 tiles added"));

    std::vector<TileData> t0 = tile_of(m, o, 0);
    {
        auto two = t0;
        two.pop_back();
        CHECK_THAT(message([&] { w.add_tile(0, two); }), Contains("2 channels given, the material has 3"));
        auto few = t0;
        few[1].membership.pop_back();
        REQUIRE_THROWS_AS(w.add_tile(0, few), std::invalid_argument);
        CHECK_THAT(message([&] { w.add_tile(0, few); }), Contains("tile 0, channel U: membership has 15 entries, the tile has 16 patches"));
        few = t0;
        few[2].counts.push_back(0);
        CHECK_THAT(message([&] { w.add_tile(0, few); }), Contains("channel V: counts has 17 entries"));
        auto k = t0;
        k[0].membership[5] = 3;
        CHECK_THAT(message([&] { w.add_tile(0, k); }), Contains("patch 5 of the tile: membership 3 is not < K = 3"));
        auto tau = t0;
        tau[0].counts[2] = 13;
        CHECK_THAT(message([&] { w.add_tile(0, tau); }), Contains("count 13 exceeds tau = 12"));
        auto sum = t0;
        sum[0].values.pop_back();
        CHECK_THAT(message([&] { w.add_tile(0, sum); }), Contains("values given, the counts sum to"));
        auto loc = t0;
        REQUIRE(!loc[1].locations.empty());
        loc[1].locations[0] = 4 * 3 * 5 * 4;
        CHECK_THAT(message([&] { w.add_tile(0, loc); }), Contains("location 0 is 240, not < m1*m2*nL*nV = 240"));
        auto patches = t0;
        patches[0].patches = material_tile_patches(m, o, 1);
        CHECK_THAT(message([&] { w.add_tile(0, patches); }), Contains("patches differ from tile_patches(0)"));
    }
    // Nothing of the refused calls reached the file: the rest gives the right bytes.
    REQUIRE(w.next_tile() == 0);
    for (uint32_t t = 0; t < 4; ++t) w.add_tile(t, tile_of(m, o, t));
    CHECK_THAT(message([&] { w.add_tile(3, tile_of(m, o, 3)); }), Contains("tile 3 does not exist") || Contains("tile 3 given"));
    REQUIRE(!fs::exists(path));
    w.finish();
    REQUIRE(file_bytes(path) == whole);
    REQUIRE_THROWS_AS(w.finish(), std::logic_error);
    CHECK_THAT(message([&] { w.finish(); }), Contains("finish() called twice"));
    CHECK_THAT(message([&] { w.add_tile(0, t0); }), Contains("add_tile after finish()"));
    REQUIRE(file_bytes(path) == whole);
    REQUIRE(files_in(dir) == 1);
}

TEST_CASE("stream writer: an abandoned or refused write leaves nothing at the target") {
    const Material m = test::random_material({}, 43);
    const WriteOptions o = options(StreamEncoding::Plain, 2, 2, true);
    const std::string dir = test::temp_dir("stream-writer-abandon");
    const std::string path = dir + "/m.btfz";
    {
        MaterialStreamWriter w(path, header_of(m), o);
        w.add_tile(0, tile_of(m, o, 0));
        REQUIRE(files_in(dir) == 1);  // the temporary, in the target's folder
        REQUIRE(fs::directory_iterator(dir)->path().filename().string().rfind("m.btfz.tmp-", 0) == 0);
    }
    REQUIRE(files_in(dir) == 0);

    // An existing file stays as it was when a rewrite is abandoned.
    write_material(path, m, o);
    const std::vector<uint8_t> before = file_bytes(path);
    {
        MaterialStreamWriter w(path, header_of(test::random_material({}, 44)), o);
        for (uint32_t t = 0; t + 1 < w.tile_count(); ++t) w.add_tile(t, tile_of(m, o, t));
        REQUIRE_THROWS_AS(w.finish(), std::logic_error);  // the last tile is missing
    }
    REQUIRE(file_bytes(path) == before);
    REQUIRE(files_in(dir) == 1);

    // A header the writer refuses creates no file; a folder that does not exist is an IoError naming it.
    Material bad = header_of(m);
    bad.K = 0;
    REQUIRE_THROWS_AS(MaterialStreamWriter(dir + "/bad.btfz", bad, o), std::invalid_argument);
    bad = header_of(m);
    bad.channels[1].name = 'Y';
    REQUIRE_THROWS_AS(MaterialStreamWriter(dir + "/bad.btfz", bad, o), std::invalid_argument);
    REQUIRE_THROWS_AS(MaterialStreamWriter(dir + "/bad.btfz", header_of(m), options(StreamEncoding::Plain, 0, 2, true)),
                      std::invalid_argument);
    REQUIRE(files_in(dir) == 1);
    try {
        MaterialStreamWriter w(dir + "/missing/m.btfz", header_of(m), o);
        FAIL("no IoError");
    } catch (const IoError& e) {
        CHECK_THAT(std::string(e.what()), Catch::Matchers::Contains(dir + "/missing/m.btfz.tmp-"));
    }
    REQUIRE(files_in(dir) == 1);

    // Moved-from and moved-to writers: one temporary, removed once.
    {
        MaterialStreamWriter a(dir + "/moved.btfz", header_of(m), o);
        MaterialStreamWriter b = std::move(a);
        b.add_tile(0, tile_of(m, o, 0));
        REQUIRE(files_in(dir) == 2);
    }
    REQUIRE(files_in(dir) == 1);
}

TEST_CASE("stream writer: a material naming an external ensemble") {
    const Material m = test::random_material({}, 47);
    const std::string dir = test::temp_dir("stream-writer-external");
    write_ensemble(dir + "/shared.btfz", test::ensemble_of(m));
    WriteOptions o = options(StreamEncoding::Layered, 3, 3, true);
    o.external_ensemble = dir + "/shared.btfz";
    Material h = header_of(m);
    for (SparseChannel& ch : h.channels) ch.ensemble = Ensemble{};  // not needed: the file has them
    MaterialStreamWriter w(dir + "/m.btfz", h, o);
    for (uint32_t t = 0; t < w.tile_count(); ++t) w.add_tile(t, tile_of(m, o, t));
    w.finish();
    REQUIRE(file_bytes(dir + "/m.btfz") == write_material_memory(m, o));
    REQUIRE(read_material(dir + "/m.btfz").channels[2].values == m.channels[2].values);
}

TEST_CASE("stream writer: tiles encoded on several threads, added in order, give the same bytes") {
    test::Params p;
    p.width = 61;
    p.height = 47;
    p.tau = 20;
    const Material m = test::random_material(p, 53);  // 16 x 16 patches
    for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
        const WriteOptions o = options(s, 3, 3, true);  // 6 x 6 tiles, edge tiles of one patch column and row
        const std::vector<uint8_t> whole = write_material_memory(m, o);
        std::vector<uint8_t> out;
        MaterialStreamWriter w(out, header_of(m), o);
        const uint32_t T = w.tile_count();
        REQUIRE(T == 36);
        std::vector<EncodedTile> encoded(T);
        std::vector<std::thread> pool;
        for (uint32_t k = 0; k < 4; ++k)
            pool.emplace_back([&, k] {
                for (uint32_t t = T - 1 - k; t < T; t -= 4) encoded[t] = w.encode_tile(t, tile_of(m, o, t));  // from the end
            });
        for (auto& th : pool) th.join();
        uint64_t stored = 0;
        for (uint32_t t = 0; t < T; ++t) {
            REQUIRE(encoded[t].tile() == t);
            stored += encoded[t].stored_bytes();
        }
        REQUIRE(stored > 0);
        REQUIRE(stored < whole.size());
        EncodedTile later = std::move(encoded[1]);
        REQUIRE_THROWS_AS(w.add_encoded(std::move(later)), std::logic_error);  // tile 0 first
        w.add_encoded(std::move(encoded[0]));
        REQUIRE_THROWS_AS(w.add_encoded(std::move(encoded[0])), std::logic_error);  // added already
        {
            std::vector<uint8_t> other_out;
            MaterialStreamWriter other(other_out, header_of(m), o);
            EncodedTile foreign = other.encode_tile(1, tile_of(m, o, 1));
            REQUIRE_THROWS_WITH(w.add_encoded(std::move(foreign)), Catch::Matchers::Contains("encoded by another writer"));
        }
        w.add_encoded(std::move(later));  // still intact after the refusal
        for (uint32_t t = 2; t < T; ++t) w.add_encoded(std::move(encoded[t]));
        w.finish();
        REQUIRE(out == whole);
    }
}

TEST_CASE("stream writer: a material of more than 16 MB (chunks compressed on several threads) gives the reference bytes") {
    // write_material_memory hands tiles to the chunk writer in groups of about 16 MB, whose chunks
    // are compressed on several threads (ChunkWriter::add_all) from 4 MB of payloads: the bytes must
    // be those of the sequential reference assembler, group boundaries and thread count whatever.
    test::Params p;
    p.width = 240;
    p.height = 240;  // 60 x 80 = 4800 patches of 4 x 3 texels
    p.nL = p.nV = 8;   // a core of 4 x 3 x 64 = 768
    p.tau = 300;
    p.full = true;   // 4800 x 300 x 3 = 4.32 M coefficients: 21.6 MB plain, 21.6 MB layered
    const Material m = test::random_material(p, 61);
    for (StreamEncoding s : {StreamEncoding::Plain, StreamEncoding::Layered}) {
        const WriteOptions o = options(s, 8, 8, true);
        const std::vector<RawChunk> chunks = material_chunks(m, o);
        uint64_t payload = 0;
        for (const RawChunk& c : chunks) payload += c.payload.size();
        REQUIRE(payload > (20u << 20));
        const std::vector<uint8_t> whole = write_material_memory(m, o);
        REQUIRE(whole == reference_assemble(chunks, s == StreamEncoding::Layered ? 1 : 0, true, o.zstd_level));
        const Material back = read_material_memory(whole.data(), whole.size());
        REQUIRE(back.channels.size() == 3);
        CHECK(back.channels[2].counts == m.channels[2].counts);
    }
}

#if defined(__unix__)
#include <sys/resource.h>

TEST_CASE("stream writer: a failed write is an IoError naming the file, and leaves nothing") {
    test::Params p;
    p.width = 80;
    p.height = 80;
    p.tau = 40;
    const Material m = test::random_material(p, 59);
    const WriteOptions o = options(StreamEncoding::Plain, 2, 2, false);
    const std::string dir = test::temp_dir("stream-writer-io");
    const std::string path = dir + "/m.btfz";
    REQUIRE(write_material_memory(m, o).size() > 64 * 1024);
    std::string what;
    bool later_refused = false;
    struct Restore {  // the process's file size limit and SIGXFSZ handler come back however the block ends
        rlimit limit{};
        void (*handler)(int) = nullptr;
        ~Restore() {
            setrlimit(RLIMIT_FSIZE, &limit);
            std::signal(SIGXFSZ, handler);
        }
    };
    rlimit old{};
    REQUIRE(getrlimit(RLIMIT_FSIZE, &old) == 0);
    {
        Restore restore{old, std::signal(SIGXFSZ, SIG_IGN)};
        MaterialStreamWriter w(path, header_of(m), o);
        // From here on files may not grow past 16 KiB beyond the header chunks: writes fail with EFBIG.
        rlimit small = old;
        small.rlim_cur = w.bytes_written() + 16 * 1024;
        REQUIRE(setrlimit(RLIMIT_FSIZE, &small) == 0);
        try {
            for (uint32_t t = 0; t < w.tile_count(); ++t) w.add_tile(t, tile_of(m, o, t));
        } catch (const IoError& e) {
            what = e.what();
        }
        try {
            w.add_tile(w.next_tile(), tile_of(m, o, w.next_tile()));
        } catch (const std::logic_error& e) {
            later_refused = std::string(e.what()).find("after an earlier write failed") != std::string::npos;
        }
        REQUIRE_THROWS_AS(w.finish(), std::logic_error);
    }
    CHECK_THAT(what, Catch::Matchers::Contains("cannot write " + path + ".tmp-") && Catch::Matchers::Contains("at offset"));
    CHECK(later_refused);
    CHECK(files_in(dir) == 0);
    write_material(path, m, o);  // the limit is back: the same write succeeds
    REQUIRE(file_bytes(path) == write_material_memory(m, o));
}
#endif
