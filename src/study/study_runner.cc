#include "study/study_runner.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include "formfind/atomic_file.h"
#include "study/result_store.h"
#include "study/transport.h"

namespace tensegrity::study {
namespace {

namespace fs = std::filesystem;

class LocalTransport final : public Transport {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void Broadcast(std::int64_t*) override {}
  void Broadcast(std::string*) override {}
  void Broadcast(std::vector<std::int64_t>*) override {}
  std::int64_t Sum(std::int64_t value) override { return value; }
  std::int64_t Max(std::int64_t value) override { return value; }
  Chunk Request(bool) override { return {}; }
  void Serve(std::int64_t, const std::function<Chunk(bool)>&) override {}
  void Barrier() override {}
  std::vector<std::string> Gather(const std::string& text) override { return {text}; }
};

// Rank 0's dispenser of pending-list positions: guided chunks (a quarter of the remaining work
// per worker, at most kMaxChunk), so early requests are cheap and the end stays balanced.
class Dispenser {
 public:
  static constexpr std::int64_t kMaxChunk = 64;
  Dispenser(std::int64_t limit, std::int64_t workers, const std::atomic<bool>* interrupt)
      : limit_(limit), workers_(std::max<std::int64_t>(workers, 1)), interrupt_(interrupt) {}
  Chunk Next(bool stopping) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping || (interrupt_ && interrupt_->load()) || next_ >= limit_) return {};
    const std::int64_t size =
        std::clamp<std::int64_t>((limit_ - next_) / (4 * workers_), 1, kMaxChunk);
    Chunk chunk{.begin = next_, .end = std::min(limit_, next_ + size)};
    next_ = chunk.end;
    return chunk;
  }

 private:
  std::mutex mutex_;
  std::int64_t next_ = 0;
  const std::int64_t limit_;
  const std::int64_t workers_;
  const std::atomic<bool>* interrupt_;
};

bool Interrupted(const std::atomic<bool>* interrupt) { return interrupt && interrupt->load(); }

// The summary's fields of results (TaskResult less its details), packed as raw bytes for the
// trip to rank 0: building and reading nlohmann::json objects cost ~10 us per row, as much as a
// cheap task. The ranks of one study run the same build on machines of one byte order, so the
// bytes are those of the values themselves (doubles exact).
void PackValue(const void* value, std::size_t bytes, std::string* out) {
  out->append(static_cast<const char*>(value), bytes);
}
void PackString(const std::string& text, std::string* out) {
  const std::uint64_t length = text.size();
  PackValue(&length, sizeof length, out);
  out->append(text);
}
std::string PackRows(const std::vector<TaskResult>& rows) {
  std::string out;
  for (const TaskResult& row : rows) {
    PackValue(&row.index, sizeof row.index, &out);
    PackValue(&row.seed, sizeof row.seed, &out);
    PackString(row.status, &out);
    PackValue(&row.score, sizeof row.score, &out);
    PackValue(&row.iterations, sizeof row.iterations, &out);
    PackValue(&row.evaluations, sizeof row.evaluations, &out);
    PackValue(&row.time_s, sizeof row.time_s, &out);
    PackString(row.message, &out);
    const std::uint64_t parameters = row.parameters.size();
    PackValue(&parameters, sizeof parameters, &out);
    for (const auto& [name, value] : row.parameters) {
      PackString(name, &out);
      PackValue(&value, sizeof value, &out);
    }
  }
  return out;
}

class RowReader {
 public:
  explicit RowReader(const std::string& bytes) : bytes_(bytes) {}
  bool done() const { return at_ == bytes_.size(); }
  template <typename T>
  void Value(T* value) {
    Need(sizeof *value);
    std::memcpy(value, bytes_.data() + at_, sizeof *value);
    at_ += sizeof *value;
  }
  void String(std::string* text) {
    std::uint64_t length = 0;
    Value(&length);
    Need(length);
    text->assign(bytes_.data() + at_, length);
    at_ += length;
  }

 private:
  void Need(std::uint64_t bytes) const {
    if (bytes > bytes_.size() - at_) throw std::runtime_error("a rank sent truncated result rows");
  }
  const std::string& bytes_;
  std::size_t at_ = 0;
};

void UnpackRows(const std::string& bytes, std::vector<TaskResult>* rows) {
  RowReader reader(bytes);
  while (!reader.done()) {
    TaskResult row;
    reader.Value(&row.index);
    reader.Value(&row.seed);
    reader.String(&row.status);
    reader.Value(&row.score);
    reader.Value(&row.iterations);
    reader.Value(&row.evaluations);
    reader.Value(&row.time_s);
    reader.String(&row.message);
    std::uint64_t parameters = 0;
    reader.Value(&parameters);
    for (std::uint64_t p = 0; p < parameters; ++p) {
      std::string name;
      double value = 0;
      reader.String(&name);
      reader.Value(&value);
      row.parameters.emplace(std::move(name), value);
    }
    rows->push_back(std::move(row));
  }
}

}  // namespace

#ifndef TENSEGRITY_WITH_MPI
bool MpiCompiled() { return false; }
std::unique_ptr<Transport> MakeMpiTransport(bool*) {
  throw std::runtime_error("this build has no MPI; configure with -DTENSEGRITY_WITH_MPI=ON");
}
#endif

std::unique_ptr<Transport> MakeLocalTransport() { return std::make_unique<LocalTransport>(); }

bool LaunchedByMpiLauncher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK",
                           "MPI_LOCALNRANKS"}) {
    if (std::getenv(name)) return true;
  }
  return false;
}

bool StudyRunOptions::IsValid(std::string* why) const {
  if (spec_path.empty()) {
    *why = "study spec path is empty; must name a JSON file";
  } else if (out.empty()) {
    *why = "--out is empty; must name the output folder";
  } else if (threads < 1 || threads > 1024) {
    *why = "--threads = " + std::to_string(threads) + "; must be in [1, 1024]";
  } else if (max_tasks < 1) {
    *why = "--max-tasks = " + std::to_string(max_tasks) + "; must be >= 1";
  } else {
    return true;
  }
  return false;
}

StudyRunReport RunStudy(const StudyRunOptions& options, std::ostream& out) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (options.use_mpi && !MpiCompiled() && LaunchedByMpiLauncher()) {
    std::cerr << "tensegrity: warning: started by an MPI launcher, but this build has no MPI "
                 "(configure with -DTENSEGRITY_WITH_MPI=ON): every process runs the whole study\n";
  }
  bool threads_ok = true;
  std::unique_ptr<Transport> transport =
      options.use_mpi && MpiCompiled() && LaunchedByMpiLauncher() ? MakeMpiTransport(&threads_ok)
                                                                  : MakeLocalTransport();
  const auto wall_start = std::chrono::steady_clock::now();  // after MPI's start-up
  StudyRunReport report;
  report.rank = transport->rank();
  const bool root = transport->rank() == 0;

  // Rank 0 prepares; the others learn whether it worked before anything else.
  std::string text;
  std::vector<std::int64_t> pending;
  std::int64_t status = 0;
  std::exception_ptr failure;
  std::optional<StudyContext> context;
  if (root) {
    try {
      try {
        text = ReadFile(options.spec_path);
      } catch (const std::runtime_error& e) {
        throw std::invalid_argument(std::string("study spec: ") + e.what());
      }
      const StudySpec spec = ParseStudySpec(text, options.spec_path,
                                            fs::path(options.spec_path).parent_path().string());
      try {
        context = StudyContext::Make(spec);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(options.spec_path + ": " + e.what());
      }
      const ResultStore store(options.out, spec);
      store.Prepare();
      pending = store.PendingTasks();
    } catch (const std::invalid_argument&) {
      status = 2;
      failure = std::current_exception();
    } catch (const std::exception&) {
      status = 1;
      failure = std::current_exception();
    }
  }
  transport->Broadcast(&status);
  if (status != 0) {
    if (failure) std::rethrow_exception(failure);
    report.exit_status = static_cast<int>(status);
    return report;
  }
  transport->Broadcast(&text);
  transport->Broadcast(&pending);
  // The other ranks build their own context (a model file must be readable on every node); if
  // one cannot, every rank stops before any task is handed out.
  std::string local_failure;
  if (!root) {
    try {
      context = StudyContext::Make(ParseStudySpec(
          text, options.spec_path, fs::path(options.spec_path).parent_path().string()));
    } catch (const std::exception& e) {
      local_failure = e.what();
    }
  }
  if (transport->Max(local_failure.empty() ? 0 : 1) != 0) {
    std::cerr << "tensegrity: rank " << transport->rank() << ": "
              << (local_failure.empty() ? "another rank could not prepare the study" : local_failure)
              << "\n";
    report.exit_status = 1;
    return report;
  }
  const StudySpec& spec = context->spec;
  const ResultStore store(options.out, spec);
  const TaskExecutor executor = options.executor ? options.executor : TaskExecutor(&ExecuteTask);
  const int num_cables = context->base->num_cables();

  // Worker threads: on rank 0 they draw chunks from the dispenser directly; on other ranks via
  // Request() (which needs MPI_THREAD_SERIALIZED for more than one thread).
  const int threads = root || threads_ok ? options.threads : 1;
  const std::int64_t workers = transport->Sum(threads);
  const std::int64_t limit =
      std::min<std::int64_t>(static_cast<std::int64_t>(pending.size()), options.max_tasks);
  Dispenser dispenser(limit, workers, options.interrupt);
  std::atomic<std::int64_t> ran{0};
  std::mutex error_mutex;
  std::string io_error;
  // The rows (results without their details) of the tasks this process ran, for the summary: it
  // then reads back only the result files of earlier runs instead of every file (a serial phase
  // that, for cheap tasks, cost as much as running them; BENCHMARKS.md, sweep_benchmark).
  std::mutex rows_mutex;
  std::vector<TaskResult> rows;
  std::atomic<bool> stop{false};
  auto next = [&](bool stopping) {
    return root ? dispenser.Next(stopping) : transport->Request(stopping);
  };
  auto work = [&]() {
    for (Chunk chunk = next(false); !chunk.empty(); chunk = next(false)) {
      for (std::int64_t position = chunk.begin; position < chunk.end; ++position) {
        if (stop.load() || Interrupted(options.interrupt)) break;
        const TaskSpec task = ExpandTask(spec, pending[position], num_cables);
        const TaskResult result = executor(*context, task, options.interrupt);
        if (result.status == "interrupted") break;
        try {
          store.Write(result);
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lock(error_mutex);
          if (io_error.empty()) io_error = e.what();
          stop.store(true);
          break;
        }
        {
          TaskResult row = result;
          row.details = nlohmann::json::object();
          std::lock_guard<std::mutex> lock(rows_mutex);
          rows.push_back(std::move(row));
        }
        const std::int64_t done = ++ran;
        if (!options.quiet && root && (done % 100 == 0 || done == limit)) {
          std::cerr << "\r  " << done << " tasks run by this process (" << limit << " pending in all)   "
                    << std::flush;
        }
      }
      if (stop.load() || Interrupted(options.interrupt)) {
        next(true);  // this worker quits (on rank 0: a no-op)
        return;
      }
    }
  };
  const auto run_start = std::chrono::steady_clock::now();
  std::vector<std::thread> pool;
  if (root) {
    for (int t = 0; t < threads; ++t) pool.emplace_back(work);
    transport->Serve(workers - threads, [&](bool stopping) { return dispenser.Next(stopping); });
  } else {
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
  }
  for (std::thread& thread : pool) thread.join();
  if (!options.quiet && root && limit > 0) std::cerr << "\n";

  const std::int64_t ran_everywhere = transport->Sum(ran.load());
  const std::int64_t io_failed = transport->Max(io_error.empty() ? 0 : 1);
  transport->Barrier();
  const auto summary_start = std::chrono::steady_clock::now();
  if (!io_error.empty()) throw std::runtime_error(io_error);
  if (io_failed) {
    report.exit_status = 1;
    if (!root) return report;
  }
  // Every rank's rows to rank 0 (PackRows); if they are too large for one message, rank 0 reads
  // every result file back instead.
  const std::string row_text = root ? std::string() : PackRows(rows);
  std::optional<std::vector<std::string>> gathered;
  if (!io_failed) {  // known to every rank: all or none of them gather
    try {
      gathered = transport->Gather(row_text);
    } catch (const std::length_error&) {
    }
  }
  if (!root) {
    report.exit_status = Interrupted(options.interrupt) ? 130 : 0;
    return report;
  }
  std::vector<TaskResult> results;
  if (gathered) {
    for (std::size_t r = 1; r < gathered->size(); ++r) UnpackRows((*gathered)[r], &rows);
    std::sort(rows.begin(), rows.end(),
              [](const TaskResult& a, const TaskResult& b) { return a.index < b.index; });
    results = store.ReadAllExcept(std::move(rows));
  } else {
    results = store.ReadAll();
  }
  StudySummary summary = Summarize(spec, std::move(results));
  summary.ran = ran_everywhere;
  summary.skipped = spec.NumTasks() - static_cast<std::int64_t>(pending.size());
  summary.processes = transport->size();
  summary.threads = options.threads;
  const auto summary_end = std::chrono::steady_clock::now();
  auto seconds = [](auto from, auto to) { return std::chrono::duration<double>(to - from).count(); };
  summary.wall_time_s = seconds(wall_start, summary_end);
  summary.prepare_time_s = seconds(wall_start, run_start);
  summary.run_time_s = seconds(run_start, summary_start);
  summary.summary_time_s = seconds(summary_start, summary_end);
  WriteFileAtomically((fs::path(options.out) / "summary.csv").string(), SummaryCsv(summary));
  WriteFileAtomically((fs::path(options.out) / "summary.json").string(),
                      SummaryJson(summary).dump(2) + "\n");
  PrintSummary(summary, out);
  if (io_failed) {
    report.exit_status = 1;
  } else if (summary.complete()) {
    report.exit_status = 0;
  } else {
    report.exit_status = Interrupted(options.interrupt) ? 130 : 3;
  }
  report.summary = std::move(summary);
  return report;
}

}  // namespace tensegrity::study
