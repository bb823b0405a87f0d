// Running the pipelines over many processes with MPI (issue 12): Open MPI (or any MPI) found by
// CMake's FindMPI, compiled in when BTFZ_MPI is on (BTFZ_HAVE_MPI). Without it, or in a process
// not started by mpirun, everything here is "rank 0 of 1" and the pipelines run as one process.
//
// train: pipeline::train splits the training points over the ranks by fixed blocks
// (engine::kTrainBlockBatches batches each, engine/train.hpp); rank r computes the contiguous
// blocks [total r / size, total (r + 1) / size), the block accumulators go to rank 0 (Gatherv),
// which adds them in block order and broadcasts the sum, so every rank takes the same Procrustes
// update and the result is bit-identical for any number of ranks (and to a run without MPI).
// Rank 0 alone computes the source statistics (broadcast), writes checkpoints and the output.
//
// compress-many: rank 0 hands out the materials of a list one at a time to the ranks that ask
// (MPI_Send / MPI_Recv), and gathers their results.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "btfz/engine/train.hpp"
#include "btfz/model.hpp"

namespace btfz::pipeline::mpi {

// True when this library was built with MPI.
bool built();

struct World {
    int rank = 0, size = 1;
    bool active = false;  // MPI is initialised (this process is one of `size` ranks)
};

// The process's place in the job. The first call initialises MPI when the library was built with
// it and the process was started by an MPI launcher (OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK in
// the environment), or picks up an MPI initialised by the host (mpi4py); MPI is then finalised at
// exit. Otherwise rank 0 of 1, and MPI is never touched.
World world();

// Ends the whole job: prints `message` (with the rank) on stderr and calls MPI_Abort, so the other
// ranks do not wait forever for this one. Without MPI: prints and exits with `code`.
[[noreturn]] void abort_job(const std::string& message, int code);

// The device selector of this rank (engine::Backend syntax). "local-rank": the Vulkan device whose
// position among the machine's Vulkan GPUs (CPU rasterisers left out) is this rank's rank on its
// machine (OMPI_COMM_WORLD_LOCAL_RANK, MPI_LOCALRANKID), modulo their number; the native backend
// where there is none. "A,B,...": entry local-rank
// modulo the count (one selector per rank of a machine). Anything else: unchanged (all ranks).
std::string device_for_rank(const std::string& selector);
int local_rank();

// Collective: true on every rank when any rank passes true.
bool any(bool flag);
// Collective: rank 0's values on every rank.
void broadcast(Preprocess& p);
void broadcast(std::string& s);
// Collective: every rank's `v` on rank 0, in rank order (elsewhere: {v}).
std::vector<double> gather(double v);
// Collective: waits for every rank.
void barrier();

// The MPI split of a training pass (see the top of this file); nullptr when the job has one rank.
// Test hook: BTFZ_MPI_TEST_DIE_RANK=R and BTFZ_MPI_TEST_DIE_ITERATION=I make rank R kill itself
// (SIGKILL) at the start of its I-th combine (0 = the first pass of the first channel), to check
// that a dead rank stops the job; with BTFZ_MPI_TEST_DIE_MODE=throw it throws instead (an error on
// one rank, which the command turns into MPI_Abort with a message naming the rank).
std::unique_ptr<engine::TrainDistribution> make_train_distribution();

// Communication statistics of the distributions made so far in this process (bench train).
struct CommStats {
    uint64_t combines = 0;
    double seconds = 0;         // inside combine (gather, sum on rank 0, broadcast), this rank
    uint64_t bytes_sent = 0;    // by this rank
    uint64_t bytes_received = 0;
};
CommStats comm_stats();

// A dynamic work queue over `n` items. Without MPI, or with one rank: work(i) for every i in order
// on this process. With several ranks: rank 0 only hands out items (the next index to each rank
// that asks, polling so that it does not hold a core) and collects the results; ranks 1.. run
// work(i) for the items they get. Returns the results by item on rank 0 (empty elsewhere).
// `done(i, result)` is called on rank 0 as each result arrives (e.g. to write a summary as it grows).
// An exception in work() on a worker ends the job through abort_job.
std::vector<std::string> work_queue(uint64_t n, const std::function<std::string(uint64_t)>& work,
                                    const std::function<void(uint64_t, const std::string&)>& done = {});

}  // namespace btfz::pipeline::mpi
