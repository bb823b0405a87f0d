// A command run as one rank of an MPI job (pipeline/distributed.hpp): an exception on any rank
// ends the whole job with a message naming the rank (MPI_Abort), instead of leaving the other
// ranks waiting for it forever. With one rank (or without MPI) exceptions go to main() as usual.
#pragma once

#include <exception>
#include <string>

#include "btfz/format.hpp"
#include "btfz/pipeline/distributed.hpp"
#include "btfz/pipeline/params.hpp"
#include "btfz/pipeline/pipeline.hpp"
#include "cli.hpp"

namespace btfz::cmd {

template <class F>
int run_as_rank(const char* command, F&& f) {
    const pipeline::mpi::World w = pipeline::mpi::world();
    if (!w.active || w.size == 1) return f();
    try {
        return f();
    } catch (const std::exception& e) {
        // The exit codes of main()'s table (cli.hpp).
        int code = cli::kFailed;
        if (dynamic_cast<const cli::UsageError*>(&e) || dynamic_cast<const pipeline::ParamError*>(&e)) code = cli::kUsage;
        else if (dynamic_cast<const IoError*>(&e)) code = cli::kIo;
        else if (dynamic_cast<const pipeline::InputError*>(&e) || dynamic_cast<const FormatError*>(&e) ||
                 dynamic_cast<const cli::InputError*>(&e))
            code = cli::kInvalid;
        pipeline::mpi::abort_job(std::string("btfz ") + command + ": " + e.what() + " (stopping the MPI job)", code);
    }
}

}  // namespace btfz::cmd
