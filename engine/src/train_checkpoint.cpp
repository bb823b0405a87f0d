// Training checkpoint: a small binary file with the exact float32 dictionaries and the loop state,
// so that resuming gives bit for bit the result of an uninterrupted run. Written atomically
// (temporary file next to the target, then rename), so an interruption never leaves half a file.
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "btfz/engine/train.hpp"

namespace btfz::engine {

namespace {

const char kMagic[8] = {'B', 'T', 'F', 'Z', 'T', 'R', 'C', 'K'};
constexpr uint32_t kVersion = 3;  // 2: per-round entropy and confident counts, point count; 3: joint rank

struct Out {
    std::string b;
    template <class T>
    void pod(const T& v) { b.append(reinterpret_cast<const char*>(&v), sizeof v); }
    template <class T>
    void vec(const std::vector<T>& v) {
        pod(uint64_t(v.size()));
        b.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
    void str(const std::string& s) { pod(uint64_t(s.size())); b += s; }
};

struct In {
    const std::string& b;
    size_t at = 0;
    const std::string& path;
    void need(uint64_t n) {
        if (n > b.size() - at) throw std::runtime_error(path + ": truncated or corrupt training checkpoint");
    }
    template <class T>
    T pod() {
        need(sizeof(T));
        T v;
        std::memcpy(&v, b.data() + at, sizeof v);
        at += sizeof v;
        return v;
    }
    template <class T>
    std::vector<T> vec() {
        const uint64_t n = pod<uint64_t>();
        if (n > (b.size() - at) / sizeof(T)) need(~0ull);
        std::vector<T> v(n);
        std::memcpy(v.data(), b.data() + at, n * sizeof(T));
        at += n * sizeof(T);
        return v;
    }
    std::string str() {
        const uint64_t n = pod<uint64_t>();
        need(n);
        std::string s = b.substr(at, n);
        at += n;
        return s;
    }
};

}  // namespace

void write_train_checkpoint(const std::string& path, const TrainCheckpoint& c) {
    Out o;
    o.b.append(kMagic, 8);
    o.pod(kVersion);
    o.str(c.params_json);
    o.pod(uint32_t(c.states.size()));
    for (size_t i = 0; i < c.states.size(); ++i) {
        const TrainState& s = c.states[i];
        o.pod(c.channel_names.at(i));
        o.pod(s.ensemble.K);
        o.pod(s.ensemble.shape);
        o.pod(s.ensemble.joint_rank);
        for (int j = 0; j < 4; ++j) o.vec(s.ensemble.mode[j]);
        o.pod(s.round);
        o.pod(s.iteration);
        o.pod(s.beta);
        o.pod(uint8_t(s.done));
        o.pod(s.seconds);
        o.pod(uint32_t(s.rounds.size()));
        for (const auto& r : s.rounds) {
            o.pod(r.beta);
            o.pod(r.iterations);
            o.vec(r.objective);
            o.vec(r.mean_error);
            o.vec(r.dict_change);
            o.pod(r.binary);
            o.pod(r.entropy);
            o.vec(r.confident);
        }
        o.vec(s.mass);
        o.vec(s.hard);
        o.pod(s.points);
    }
    const std::string tmp = path + ".tmp." + std::to_string(::getpid());
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw std::runtime_error(tmp + ": cannot create checkpoint");
    const bool ok = std::fwrite(o.b.data(), 1, o.b.size(), f) == o.b.size() && std::fflush(f) == 0 &&
                    ::fsync(fileno(f)) == 0;
    if (std::fclose(f) != 0 || !ok) {
        std::remove(tmp.c_str());
        throw std::runtime_error(tmp + ": cannot write checkpoint");
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        std::remove(tmp.c_str());
        throw std::runtime_error(path + ": cannot rename checkpoint into place");
    }
}

TrainCheckpoint read_train_checkpoint(const std::string& path) {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw std::runtime_error(path + ": cannot open training checkpoint");
    std::string b;
    char buf[65536];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.append(buf, n);
    std::fclose(f);
    if (b.size() < 12 || std::memcmp(b.data(), kMagic, 8) != 0)
        throw std::runtime_error(path + ": not a btfz training checkpoint");
    In in{b, 8, path};
    const uint32_t version = in.pod<uint32_t>();
    if (version < 1 || version > kVersion) throw std::runtime_error(path + ": unsupported checkpoint version");
    TrainCheckpoint c;
    c.params_json = in.str();
    const uint32_t count = in.pod<uint32_t>();
    if (count > 3) throw std::runtime_error(path + ": corrupt training checkpoint (channels)");
    for (uint32_t i = 0; i < count; ++i) {
        TrainState s;
        c.channel_names.push_back(in.pod<char>());
        s.ensemble.K = in.pod<uint32_t>();
        s.ensemble.shape = in.pod<Shape>();
        if (version >= 3) s.ensemble.joint_rank = in.pod<uint32_t>();
        if (s.ensemble.joint_rank > uint64_t(s.ensemble.shape.nL) * s.ensemble.shape.nV)
            throw std::runtime_error(path + ": corrupt training checkpoint (joint rank)");
        for (int j = 0; j < 4; ++j) {
            s.ensemble.mode[j] = in.vec<float>();
            if (s.ensemble.mode[j].size() != uint64_t(s.ensemble.K) * s.ensemble.rows(j) * s.ensemble.atoms(j))
                throw std::runtime_error(path + ": corrupt training checkpoint (dictionary size)");
        }
        s.round = in.pod<uint32_t>();
        s.iteration = in.pod<uint32_t>();
        s.beta = in.pod<double>();
        s.done = in.pod<uint8_t>() != 0;
        s.seconds = in.pod<double>();
        const uint32_t nr = in.pod<uint32_t>();
        if (nr > 100000) throw std::runtime_error(path + ": corrupt training checkpoint (rounds)");
        for (uint32_t r = 0; r < nr; ++r) {
            TrainRound tr;
            tr.beta = in.pod<double>();
            tr.iterations = in.pod<uint32_t>();
            tr.objective = in.vec<double>();
            tr.mean_error = in.vec<double>();
            tr.dict_change = in.vec<double>();
            tr.binary = in.pod<double>();
            if (version >= 2) {
                tr.entropy = in.pod<double>();
                tr.confident = in.vec<uint64_t>();
            }
            s.rounds.push_back(std::move(tr));
        }
        s.mass = in.vec<double>();
        s.hard = in.vec<uint64_t>();
        if (version >= 2) s.points = in.pod<uint64_t>();
        c.states.push_back(std::move(s));
    }
    return c;
}

}  // namespace btfz::engine
