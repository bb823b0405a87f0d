// MPI glue of the pipelines (pipeline/distributed.hpp). Compiled with MPI when BTFZ_HAVE_MPI is
// defined (pipeline/CMakeLists.txt, BTFZ_MPI); otherwise every function is the one-process case.
#include <algorithm>
#include <chrono>
#include <climits>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>

#include "btfz/engine/context.hpp"
#include "btfz/pipeline/distributed.hpp"

#ifdef BTFZ_HAVE_MPI
#include <mpi.h>
#endif

namespace btfz::pipeline::mpi {

namespace {

CommStats g_stats;

}  // namespace

CommStats comm_stats() { return g_stats; }

int local_rank() {
    for (const char* v : {"OMPI_COMM_WORLD_LOCAL_RANK", "MPI_LOCALRANKID", "PMI_LOCAL_RANK", "SLURM_LOCALID"})
        if (const char* x = std::getenv(v))
            if (*x) return std::max(0, std::atoi(x));
    return 0;
}

std::string device_for_rank(const std::string& selector) {
    if (selector == "local-rank") {
        // GPUs only: a CPU rasteriser (lavapipe) is slower than the native backend on the same cores.
        std::vector<uint32_t> gpus;
        for (const auto& d : engine::list_devices())
            if (d.type != "cpu") gpus.push_back(d.index);
        if (gpus.empty()) return "native";
        return std::to_string(gpus[size_t(local_rank()) % gpus.size()]);
    }
    if (selector.find(',') != std::string::npos) {
        std::vector<std::string> parts;
        size_t a = 0;
        for (size_t b; (b = selector.find(',', a)) != std::string::npos; a = b + 1) parts.push_back(selector.substr(a, b - a));
        parts.push_back(selector.substr(a));
        return parts[size_t(local_rank()) % parts.size()];
    }
    return selector;
}

#ifndef BTFZ_HAVE_MPI

bool built() { return false; }
World world() { return {}; }
void abort_job(const std::string& message, int code) {
    std::fprintf(stderr, "%s\n", message.c_str());
    std::fflush(stderr);
    std::exit(code);
}
bool any(bool flag) { return flag; }
void broadcast(Preprocess&) {}
void broadcast(std::string&) {}
std::vector<double> gather(double v) { return {v}; }
void barrier() {}
std::unique_ptr<engine::TrainDistribution> make_train_distribution() { return nullptr; }
std::vector<std::string> work_queue(uint64_t n, const std::function<std::string(uint64_t)>& work,
                                    const std::function<void(uint64_t, const std::string&)>& done) {
    std::vector<std::string> out(n);
    for (uint64_t i = 0; i < n; ++i) {
        out[i] = work(i);
        if (done) done(i, out[i]);
    }
    return out;
}

#else

bool built() { return true; }

namespace {

bool launched() {
    for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK"})
        if (std::getenv(v)) return true;
    return false;
}

void wait_idle(MPI_Request& r, const char* what);

void finalize_at_exit() {
    int fin = 0;
    MPI_Finalized(&fin);
    if (fin) return;
    // Ranks that finish first wait here without holding a core (MPI_Finalize alone may spin).
    try {
        MPI_Request req;
        if (MPI_Ibarrier(MPI_COMM_WORLD, &req) == MPI_SUCCESS) wait_idle(req, "the final barrier");
    } catch (const std::exception&) {
    }
    MPI_Finalize();
}

World init_world() {
    World w;
    int inited = 0;
    MPI_Initialized(&inited);
    if (!inited) {
        if (!launched()) return w;
        if (MPI_Init(nullptr, nullptr) != MPI_SUCCESS) {
            std::fprintf(stderr, "btfz: MPI_Init failed\n");
            std::exit(4);
        }
        std::atexit(finalize_at_exit);
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &w.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &w.size);
    w.active = true;
    return w;
}

void check(int rc, const char* what) {
    if (rc == MPI_SUCCESS) return;
    char msg[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, msg, &len);
    throw std::runtime_error(std::string("MPI ") + what + " failed: " + std::string(msg, size_t(len)));
}

// Waits for a non-blocking operation by polling with short sleeps: a rank waiting for another
// (rank 0 reading the statistics, a slower rank's blocks) then leaves its core to the ranks that
// work, where a blocking MPI call would spin on it (ranks share cores; mpirun --oversubscribe).
void wait_idle(MPI_Request& r, const char* what) {
    for (;;) {
        int done = 0;
        check(MPI_Test(&r, &done, MPI_STATUS_IGNORE), what);
        if (done) return;
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
}

int as_int(uint64_t v, const char* what) {
    if (v > uint64_t(INT_MAX))
        throw std::runtime_error(std::string("MPI: ") + what + " of " + std::to_string(v) +
                                 " values exceeds one message (2^31 - 1)");
    return int(v);
}

void bcast(void* data, int count, MPI_Datatype type, const char* what) {
    MPI_Request req;
    check(MPI_Ibcast(data, count, type, 0, MPI_COMM_WORLD, &req), what);
    wait_idle(req, what);
}

// TrainAccum as doubles: Z (4 modes), 6 scalars, mass, hard, confident (counts exact below 2^53).
uint64_t accum_size(const engine::TrainAccum& a) {
    uint64_t n = 6 + 3 * a.mass.size();
    for (const auto& z : a.Z) n += z.size();
    return n;
}

void pack(const engine::TrainAccum& a, double* o) {
    for (const auto& z : a.Z) o = std::copy(z.begin(), z.end(), o);
    *o++ = a.free_energy;
    *o++ = a.min_error;
    *o++ = a.binary;
    *o++ = a.entropy;
    *o++ = double(a.points);
    *o++ = double(a.pairs);
    for (double m : a.mass) *o++ = m;
    for (uint64_t h : a.hard) *o++ = double(h);
    for (uint64_t c : a.confident) *o++ = double(c);
}

// Into `a`, already shaped (reset) for the ensemble.
void unpack(const double* i, engine::TrainAccum& a) {
    for (auto& z : a.Z)
        for (auto& v : z) v = *i++;
    a.free_energy = *i++;
    a.min_error = *i++;
    a.binary = *i++;
    a.entropy = *i++;
    a.points = uint64_t(*i++);
    a.pairs = uint64_t(*i++);
    for (auto& m : a.mass) m = *i++;
    for (auto& h : a.hard) h = uint64_t(*i++);
    for (auto& c : a.confident) c = uint64_t(*i++);
}

long env_long(const char* name, long dflt) {
    const char* v = std::getenv(name);
    return v && *v ? std::strtol(v, nullptr, 10) : dflt;
}

class MpiDistribution final : public engine::TrainDistribution {
public:
    explicit MpiDistribution(World w) : w_(w) {}

    std::pair<uint64_t, uint64_t> blocks(uint64_t total) const override { return range(total, w_.rank); }

    void combine(const std::vector<engine::TrainAccum>& mine, uint64_t total, engine::TrainAccum& sum) override {
        if (env_long("BTFZ_MPI_TEST_DIE_RANK", -1) == w_.rank &&
            env_long("BTFZ_MPI_TEST_DIE_ITERATION", -1) == long(calls_)) {
            const char* mode = std::getenv("BTFZ_MPI_TEST_DIE_MODE");
            if (mode && std::string(mode) == "throw")
                throw std::runtime_error("BTFZ_MPI_TEST_DIE_RANK: an error on this rank at combine " + std::to_string(calls_));
            std::fprintf(stderr, "btfz: rank %d: BTFZ_MPI_TEST_DIE_RANK: killing this rank (SIGKILL) at combine %llu\n",
                         w_.rank, (unsigned long long)calls_);
            std::fflush(stderr);
            std::raise(SIGKILL);
        }
        ++calls_;
        const auto t0 = std::chrono::steady_clock::now();
        const uint64_t per = accum_size(sum);
        const auto [b0, b1] = range(total, w_.rank);
        if (mine.size() != b1 - b0) throw std::logic_error("MPI combine: block count does not match this rank's range");
        std::vector<double> send(per * mine.size());
        for (size_t b = 0; b < mine.size(); ++b) {
            if (accum_size(mine[b]) != per) throw std::logic_error("MPI combine: block accumulator of another shape");
            pack(mine[b], send.data() + b * per);
        }
        std::vector<int> counts, displs;
        std::vector<double> recv;
        if (w_.rank == 0) {
            counts.resize(size_t(w_.size));
            displs.resize(size_t(w_.size));
            for (int r = 0; r < w_.size; ++r) {
                const auto [f, l] = range(total, r);
                counts[size_t(r)] = as_int((l - f) * per, "a rank's blocks");
                displs[size_t(r)] = as_int(f * per, "the block gather");
            }
            recv.resize(as_int(total * per, "the block gather"));
        }
        MPI_Request req;
        check(MPI_Igatherv(send.data(), as_int(send.size(), "a rank's blocks"), MPI_DOUBLE, recv.data(),
                           counts.data(), displs.data(), MPI_DOUBLE, 0, MPI_COMM_WORLD, &req),
              "Gatherv of the block accumulators");
        wait_idle(req, "Gatherv of the block accumulators");
        std::vector<double> merged(per);
        if (w_.rank == 0) {
            // The blocks in block order, exactly as one process adds them (engine/train.cpp).
            engine::TrainAccum blk = sum;
            for (uint64_t b = 0; b < total; ++b) {
                unpack(recv.data() + b * per, blk);
                sum.add(blk);
            }
            pack(sum, merged.data());
        }
        bcast(merged.data(), as_int(per, "the pass sum"), MPI_DOUBLE, "Bcast of the pass sum");
        if (w_.rank != 0) unpack(merged.data(), sum);
        g_stats.combines += 1;
        g_stats.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        g_stats.bytes_sent += 8 * (send.size() + (w_.rank == 0 ? per * uint64_t(w_.size - 1) : 0));
        g_stats.bytes_received += 8 * (w_.rank == 0 ? total * per - send.size() : per);
    }

    bool any(bool flag) override { return mpi::any(flag); }

private:
    std::pair<uint64_t, uint64_t> range(uint64_t total, int r) const {
        return {total * uint64_t(r) / uint64_t(w_.size), total * uint64_t(r + 1) / uint64_t(w_.size)};
    }
    World w_;
    uint64_t calls_ = 0;
};

}  // namespace

World world() {
    static const World w = init_world();
    return w;
}

void abort_job(const std::string& message, int code) {
    const World w = world();
    if (w.active && w.size > 1) {
        std::fprintf(stderr, "rank %d of %d: %s\n", w.rank, w.size, message.c_str());
        std::fflush(stderr);
        MPI_Abort(MPI_COMM_WORLD, code);
    }
    std::fprintf(stderr, "%s\n", message.c_str());
    std::fflush(stderr);
    std::exit(code);
}

bool any(bool flag) {
    const World w = world();
    if (!w.active || w.size == 1) return flag;
    int in = flag ? 1 : 0, out = 0;
    MPI_Request req;
    check(MPI_Iallreduce(&in, &out, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD, &req), "Allreduce of a flag");
    wait_idle(req, "Allreduce of a flag");
    return out != 0;
}

void broadcast(Preprocess& p) {
    const World w = world();
    if (!w.active || w.size == 1) return;
    double head[6] = {double(p.log), double(p.log_epsilon), double(p.yuv), double(p.normalize), double(p.mean.size()),
                      double(p.ratio_chroma)};
    bcast(head, 6, MPI_DOUBLE, "Bcast of the statistics");
    p.log = head[0] != 0;
    p.log_epsilon = float(head[1]);
    p.yuv = head[2] != 0;
    p.normalize = head[3] != 0;
    p.ratio_chroma = head[5] != 0;
    const uint64_t n = uint64_t(head[4]);
    p.mean.resize(n);
    p.stddev.resize(n);
    if (n) {
        bcast(p.mean.data(), as_int(n, "the statistics"), MPI_FLOAT, "Bcast of the means");
        bcast(p.stddev.data(), as_int(n, "the statistics"), MPI_FLOAT, "Bcast of the deviations");
    }
}

void broadcast(std::string& s) {
    const World w = world();
    if (!w.active || w.size == 1) return;
    uint64_t n = s.size();
    bcast(&n, 1, MPI_UINT64_T, "Bcast of a length");
    s.resize(n);
    if (n) bcast(&s[0], as_int(n, "a text"), MPI_CHAR, "Bcast of a text");
}

std::vector<double> gather(double v) {
    const World w = world();
    if (!w.active || w.size == 1) return {v};
    std::vector<double> all(w.rank == 0 ? size_t(w.size) : 0);
    MPI_Request req;
    check(MPI_Igather(&v, 1, MPI_DOUBLE, all.data(), 1, MPI_DOUBLE, 0, MPI_COMM_WORLD, &req), "Gather");
    wait_idle(req, "Gather");
    return w.rank == 0 ? all : std::vector<double>{v};
}

void barrier() {
    const World w = world();
    if (!w.active || w.size == 1) return;
    MPI_Request req;
    check(MPI_Ibarrier(MPI_COMM_WORLD, &req), "Barrier");
    wait_idle(req, "Barrier");
}

std::unique_ptr<engine::TrainDistribution> make_train_distribution() {
    const World w = world();
    if (!w.active || w.size == 1) return nullptr;
    return std::make_unique<MpiDistribution>(w);
}

namespace {
constexpr int kTagAsk = 1, kTagItem = 2, kTagResult = 3;
constexpr uint64_t kNoMore = ~uint64_t(0);
}  // namespace

std::vector<std::string> work_queue(uint64_t n, const std::function<std::string(uint64_t)>& work,
                                    const std::function<void(uint64_t, const std::string&)>& done) {
    const World w = world();
    std::vector<std::string> out;
    if (!w.active || w.size == 1) {
        out.resize(n);
        for (uint64_t i = 0; i < n; ++i) {
            out[i] = work(i);
            if (done) done(i, out[i]);
        }
        return out;
    }
    if (w.rank == 0) {
        out.resize(n);
        uint64_t next = 0, received = 0;
        int workers = w.size - 1;
        // Messages from a worker: kTagAsk (first request, empty) or kTagResult (item index, then the
        // result text); both are answered with the next item or kNoMore.
        while (workers > 0) {
            int flag = 0;
            MPI_Status st;
            check(MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st), "Iprobe");
            if (!flag) {
                std::this_thread::sleep_for(std::chrono::milliseconds(5));  // do not hold a core
                continue;
            }
            const int src = st.MPI_SOURCE;
            int bytes = 0;
            MPI_Get_count(&st, MPI_CHAR, &bytes);
            std::string msg(size_t(bytes), '\0');
            check(MPI_Recv(bytes ? &msg[0] : nullptr, bytes, MPI_CHAR, src, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
                  "Recv");
            if (st.MPI_TAG == kTagResult) {
                if (msg.size() < 8) throw std::runtime_error("work queue: short result message");
                uint64_t i = 0;
                std::copy(msg.data(), msg.data() + 8, reinterpret_cast<char*>(&i));
                if (i >= n) throw std::runtime_error("work queue: result for an unknown item");
                out[i] = msg.substr(8);
                ++received;
                if (done) done(i, out[i]);
            }
            const uint64_t give = next < n ? next++ : kNoMore;
            check(MPI_Send(&give, 1, MPI_UINT64_T, src, kTagItem, MPI_COMM_WORLD), "Send of an item");
            if (give == kNoMore) --workers;
        }
        if (received != n) throw std::runtime_error("work queue: " + std::to_string(n - received) + " item(s) without a result");
        return out;
    }
    check(MPI_Send(nullptr, 0, MPI_CHAR, 0, kTagAsk, MPI_COMM_WORLD), "Send of a request");
    for (;;) {
        uint64_t i = 0;
        check(MPI_Recv(&i, 1, MPI_UINT64_T, 0, kTagItem, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "Recv of an item");
        if (i == kNoMore) break;
        std::string r;
        try {
            r = work(i);
        } catch (const std::exception& e) {
            abort_job(std::string("work item ") + std::to_string(i) + ": " + e.what(), 4);
        }
        std::string msg(8, '\0');
        std::copy(reinterpret_cast<const char*>(&i), reinterpret_cast<const char*>(&i) + 8, &msg[0]);
        msg += r;
        check(MPI_Send(&msg[0], as_int(msg.size(), "a result"), MPI_CHAR, 0, kTagResult, MPI_COMM_WORLD),
              "Send of a result");
    }
    return out;
}

#endif

}  // namespace btfz::pipeline::mpi
