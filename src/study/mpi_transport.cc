// The MPI transport: the only file of the toolkit that calls MPI (the C API of Open MPI).
//
// Protocol (dynamic load balancing): a worker on rank r > 0 sends rank 0 a request (tag
// kRequestTag: one int64, 1 = stopping) and gets a chunk back (tag kReplyTag: two int64, the
// [begin, end) positions in the pending list; empty = no more work). Rank 0's main thread polls
// for requests with MPI_Iprobe and sleeps when there are none (20 us, doubling up to 1 ms), and
// every wait (replies, collectives: MPI_Ibcast, MPI_Iallreduce, MPI_Ibarrier) is MPI_Test with the
// same sleeps, so that no process spins a core that a worker needs.
//
// Every call goes through its PMPI_ name (the MPI standard's profiling interface, the same
// functions): Ipopt's sequential MUMPS brings libmpiseq, whose stub MPI_Init, MPI_Comm_rank
// (always 0) and MPI_Finalize would otherwise win the dynamic symbol lookup over Open MPI's and
// make every process rank 0.
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "study/transport.h"

namespace tensegrity::study {
namespace {

constexpr int kRequestTag = 701;
constexpr int kReplyTag = 702;

// Sleeps between polls: 20 us at first, doubling up to `max_us` (1 ms by default), so that a
// process waiting for long (at the final barrier, in a collective) costs next to no CPU. Rank 0's
// serving loop and a worker waiting for its next chunk poll at most every 100 us instead: every
// chunk hand-out waits for one poll, and at 1 ms the second rank of a study of cheap tasks sat
// idle ~10 % of the time (sweep_benchmark, BENCHMARKS.md).
constexpr int kCollectiveMaxSleepUs = 1000;
constexpr int kHandOutMaxSleepUs = 100;

class Backoff {
 public:
  explicit Backoff(int max_us = kCollectiveMaxSleepUs) : max_us_(max_us) {}
  void Sleep() {
    std::this_thread::sleep_for(std::chrono::microseconds(us_));
    us_ = std::min(us_ * 2, max_us_);
  }
  void Reset() { us_ = 20; }

 private:
  int us_ = 20;
  int max_us_;
};

void Wait(MPI_Request* request, int max_sleep_us = kCollectiveMaxSleepUs) {
  int done = 0;
  Backoff backoff(max_sleep_us);
  PMPI_Test(request, &done, MPI_STATUS_IGNORE);
  while (!done) {
    backoff.Sleep();
    PMPI_Test(request, &done, MPI_STATUS_IGNORE);
  }
}

class MpiTransport final : public Transport {
 public:
  explicit MpiTransport(bool* threads_ok) {
    int provided = 0;
    PMPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
    *threads_ok = provided >= MPI_THREAD_SERIALIZED;
    PMPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    PMPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiTransport() override { PMPI_Finalize(); }

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void Broadcast(std::int64_t* value) override {
    MPI_Request request;
    PMPI_Ibcast(value, 1, MPI_INT64_T, 0, MPI_COMM_WORLD, &request);
    Wait(&request);
  }
  void Broadcast(std::string* text) override {
    std::int64_t length = static_cast<std::int64_t>(text->size());
    Broadcast(&length);
    text->resize(static_cast<std::size_t>(length));
    MPI_Request request;
    PMPI_Ibcast(text->data(), static_cast<int>(length), MPI_CHAR, 0, MPI_COMM_WORLD, &request);
    Wait(&request);
  }
  void Broadcast(std::vector<std::int64_t>* values) override {
    std::int64_t length = static_cast<std::int64_t>(values->size());
    Broadcast(&length);
    values->resize(static_cast<std::size_t>(length));
    MPI_Request request;
    PMPI_Ibcast(values->data(), static_cast<int>(length), MPI_INT64_T, 0, MPI_COMM_WORLD, &request);
    Wait(&request);
  }
  std::int64_t Sum(std::int64_t value) override { return Reduce(value, MPI_SUM); }
  std::int64_t Max(std::int64_t value) override { return Reduce(value, MPI_MAX); }

  Chunk Request(bool stopping) override {
    std::lock_guard<std::mutex> lock(mutex_);
    std::int64_t flag = stopping ? 1 : 0;
    PMPI_Send(&flag, 1, MPI_INT64_T, 0, kRequestTag, MPI_COMM_WORLD);
    std::int64_t reply[2] = {0, 0};
    MPI_Request request;
    PMPI_Irecv(reply, 2, MPI_INT64_T, 0, kReplyTag, MPI_COMM_WORLD, &request);
    Wait(&request, kHandOutMaxSleepUs);
    return Chunk{.begin = reply[0], .end = reply[1]};
  }

  void Serve(std::int64_t remote_workers, const std::function<Chunk(bool)>& next) override {
    std::int64_t finished = 0;
    Backoff backoff(kHandOutMaxSleepUs);
    while (finished < remote_workers) {
      int arrived = 0;
      MPI_Status status;
      PMPI_Iprobe(MPI_ANY_SOURCE, kRequestTag, MPI_COMM_WORLD, &arrived, &status);
      if (!arrived) {
        backoff.Sleep();
        continue;
      }
      backoff.Reset();
      std::int64_t flag = 0;
      PMPI_Recv(&flag, 1, MPI_INT64_T, status.MPI_SOURCE, kRequestTag, MPI_COMM_WORLD,
               MPI_STATUS_IGNORE);
      const Chunk chunk = next(flag != 0);
      std::int64_t reply[2] = {chunk.begin, chunk.end};
      PMPI_Send(reply, 2, MPI_INT64_T, status.MPI_SOURCE, kReplyTag, MPI_COMM_WORLD);
      if (chunk.empty()) ++finished;
    }
  }

  void Barrier() override {
    MPI_Request request;
    PMPI_Ibarrier(MPI_COMM_WORLD, &request);
    Wait(&request);
  }

  std::vector<std::string> Gather(const std::string& text) override {
    // The lengths first (rank 0 checks that they fit MPI's int counts and says so to everyone),
    // then the bytes.
    std::int64_t length = static_cast<std::int64_t>(text.size());
    std::vector<std::int64_t> lengths(rank_ == 0 ? size_ : 0);
    MPI_Request request;
    PMPI_Igather(&length, 1, MPI_INT64_T, lengths.data(), 1, MPI_INT64_T, 0, MPI_COMM_WORLD,
                 &request);
    Wait(&request);
    std::int64_t total = 0;
    for (std::int64_t l : lengths) total += l;
    std::int64_t fits = total <= std::numeric_limits<int>::max() ? 1 : 0;
    Broadcast(&fits);
    if (!fits) {
      throw std::length_error("MPI gather of " + std::to_string(total) +
                              " bytes: more than one message can carry");
    }
    std::vector<int> counts(lengths.begin(), lengths.end()), offsets(counts.size(), 0);
    for (std::size_t r = 1; r < counts.size(); ++r) offsets[r] = offsets[r - 1] + counts[r - 1];
    std::string all(static_cast<std::size_t>(total), '\0');
    PMPI_Igatherv(text.data(), static_cast<int>(text.size()), MPI_CHAR, all.data(), counts.data(),
                  offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD, &request);
    Wait(&request);
    std::vector<std::string> texts;
    for (std::size_t r = 0; r < counts.size(); ++r) texts.push_back(all.substr(offsets[r], counts[r]));
    return texts;
  }

 private:
  std::int64_t Reduce(std::int64_t value, MPI_Op op) {
    std::int64_t out = 0;
    MPI_Request request;
    PMPI_Iallreduce(&value, &out, 1, MPI_INT64_T, op, MPI_COMM_WORLD, &request);
    Wait(&request);
    return out;
  }

  int rank_ = 0;
  int size_ = 1;
  std::mutex mutex_;
};

}  // namespace

bool MpiCompiled() { return true; }

std::unique_ptr<Transport> MakeMpiTransport(bool* threads_ok) {
  return std::make_unique<MpiTransport>(threads_ok);
}

}  // namespace tensegrity::study
