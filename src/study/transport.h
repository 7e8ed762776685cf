// How the processes of a study talk: one process (LocalTransport) or MPI (mpi_transport.cc, the
// only file that calls MPI). Rank 0 prepares the study, hands out chunks of pending tasks on
// request (dynamic load balancing) and writes the summary; every rank writes its own tasks'
// result files into the shared output folder.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace tensegrity::study {

// Positions [begin, end) in the list of pending tasks; empty: no more work.
struct Chunk {
  std::int64_t begin = 0;
  std::int64_t end = 0;
  bool empty() const { return end <= begin; }
};

class Transport {
 public:
  virtual ~Transport() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Collective: rank 0's value replaces everyone's.
  virtual void Broadcast(std::int64_t* value) = 0;
  virtual void Broadcast(std::string* text) = 0;
  virtual void Broadcast(std::vector<std::int64_t>* values) = 0;
  // Collective: the sum / maximum of every rank's value, on every rank.
  virtual std::int64_t Sum(std::int64_t value) = 0;
  virtual std::int64_t Max(std::int64_t value) = 0;
  // Ranks > 0, thread-safe: asks rank 0 for the next chunk. `stopping`: this worker quits (the
  // answer is then empty). Every worker thread of a rank > 0 must end with an empty answer.
  virtual Chunk Request(bool stopping) = 0;
  // Rank 0, from the thread that created the transport: answers Request()s with `next(stopping)`
  // until `remote_workers` workers have been given an empty chunk.
  virtual void Serve(std::int64_t remote_workers, const std::function<Chunk(bool)>& next) = 0;
  // Collective barrier that does not spin a core while waiting.
  virtual void Barrier() = 0;
  // Collective: every rank's `text`, in rank order, on rank 0 (an empty vector elsewhere).
  // Throws std::length_error where the texts together exceed what one MPI message can carry
  // (2^31 − 1 bytes); callers then fall back to the shared output folder.
  virtual std::vector<std::string> Gather(const std::string& text) = 0;
};

// A single process: rank 0 of 1.
std::unique_ptr<Transport> MakeLocalTransport();

// Whether this build has MPI (configured with TENSEGRITY_WITH_MPI).
bool MpiCompiled();

// Whether this process was started by an MPI launcher (mpirun, mpiexec, srun with PMI/PMIx):
// looks for the environment variables Open MPI, MPICH and Slurm set.
bool LaunchedByMpiLauncher();

// Initialises MPI (MPI_Init_thread, MPI_THREAD_SERIALIZED) and returns the world communicator's
// transport; MPI_Finalize runs when it is destroyed. `*threads_ok` tells whether the library
// gives the thread level that lets worker threads of ranks > 0 call Request(). Throws
// std::runtime_error in a build without MPI.
std::unique_ptr<Transport> MakeMpiTransport(bool* threads_ok);

}  // namespace tensegrity::study
