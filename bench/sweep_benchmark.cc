// Throughput of a study of many cheap tasks (study/study_runner.h, the engine of `tensegrity
// sweep`) on 1 and 2 processes, and the overhead per task against the tasks' own compute time.
//
// The study: --tasks Monte Carlo solves of the six-strut ball (Table 1), each under random
// actuation forces uniform in [0, 30] N and a random stiffness in [400, 500] N/m, by dynamic
// relaxation with Barnes' stiffness masses and back-step (tens of iterations per solve: a cheap
// task, so the engine's own cost shows). Configurations, each into a fresh output folder:
//   1 process   RunStudy in this process, one worker thread (the baseline);
//   2 processes mpirun --allow-run-as-root --oversubscribe -n 2 of this binary (--child), one
//               worker thread per process, rank 0 handing out chunks (skipped without mpirun or
//               without MPI in this build);
//   1 process, 2 threads  for comparison.
// Before a time is reported, every configuration's task files are checked to be identical to the
// baseline's (less time_s) and complete; the program exits with 1 otherwise.
// Per configuration: wall time (after MPI start-up, to the summary written) and its phases
// (prepare, run the tasks, collect the results for the summary), tasks/s, parallel
// efficiency = T(1 process) / (workers × T) and the same for the run phase alone (run_eff), the tasks' own compute time (the sum of their
// time_s: building the structure, the solve, the evaluation) per task, and the overhead per task
// = (workers × wall − Σ time_s) / tasks: handing out, expanding, serialising and atomically
// writing (fsync) each result file, and reading them all back for the summary; and the CPU time
// (user + system) per task of the configuration's processes (for mpirun: mpirun and both ranks,
// start-up included), which waiting for a busy machine's cores does not inflate. For scale, the
// time of one WriteFileAtomically of a task file's size (temporary file, fsync, rename,
// directory fsync; the mean of min(200, tasks) writes into a fresh folder) is measured before
// and after the configurations: on a disk shared with other work it varies by a large factor, so
// --folder /dev/shm (tmpfs, where fsync costs next to nothing) isolates the engine's own cost.
//
// Usage: sweep_benchmark [--tasks N] [--search-tasks N] [--folder DIR] [--json FILE]
// A second study of --search-tasks (default 200) search tasks, ~10 ms each (SearchSpec), gives
// the efficiency of tasks long beside the engine's own cost.
// Defaults: 10,000 tasks; the output folders go to a new directory under --folder (default: the
// system's temporary directory), removed at the end.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/atomic_file.h"
#include "study/result_store.h"
#include "study/study_runner.h"
#include "study/transport.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace tensegrity::study;

struct Measurement {
  std::string name;
  int workers = 1;
  double wall_s = 0;
  double task_time_s = 0;
  std::int64_t tasks = 0;
  double cpu_s = 0;  // user + system CPU time of the configuration's processes
  double prepare_s = 0, run_s = 0, summary_s = 0;  // the phases of wall_s
};

// User + system CPU time so far of this process (RUSAGE_SELF, every thread) or of its waited-for
// children (RUSAGE_CHILDREN: mpirun and the ranks), s.
double CpuSeconds(int who) {
  rusage usage{};
  getrusage(who, &usage);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * t.tv_usec; };
  return s(usage.ru_utime) + s(usage.ru_stime);
}

std::string Spec(std::int64_t tasks) {
  return json{{"name", "sweep benchmark"},
              {"seed", 1},
              {"task", "solve"},
              {"solver", {{"mass_scheme", "stiffness"}, {"back_step", true}}},
              {"monte_carlo",
               {{"samples", tasks}, {"uniform", {{"stiffness", {400, 500}}}}, {"random_forces", {0, 30}}}}}
      .dump(2);
}

// Search tasks (evolution, 2 generations of 20 candidates, DR at Table 1's kinetic damping: ~10 ms
// each), over a grid of seeds: tasks long beside the engine's cost, like a real study's.
std::string SearchSpec(std::int64_t tasks) {
  std::vector<std::int64_t> seeds(static_cast<std::size_t>(tasks));
  for (std::int64_t i = 0; i < tasks; ++i) seeds[static_cast<std::size_t>(i)] = i + 1;
  return json{{"name", "sweep benchmark, searches"},
              {"seed", 1},
              {"task", "search"},
              {"search", {{"strategy", "evolution"}, {"generations", 2}, {"samples", 20}}},
              {"grid", {{"seed", seeds}}}}
      .dump(2);
}

Measurement FromSummary(const std::string& name, int workers, const fs::path& out) {
  const json summary = json::parse(tensegrity::ReadFile((out / "summary.json").string()));
  Measurement m;
  m.name = name;
  m.workers = workers;
  m.wall_s = summary["timing"]["wall_time_s"].get<double>();
  m.task_time_s = summary["timing"]["task_time_s"].get<double>();
  m.tasks = summary["aggregates"]["complete_tasks"].get<std::int64_t>();
  m.prepare_s = summary["timing"]["prepare_time_s"].get<double>();
  m.run_s = summary["timing"]["run_time_s"].get<double>();
  m.summary_s = summary["timing"]["summary_time_s"].get<double>();
  return m;
}

std::string WithoutTime(const std::string& text) {
  const std::size_t at = text.find("\"time_s\":");
  if (at == std::string::npos) return text;
  const std::size_t end = text.find_first_of(",}", at);
  return text.substr(0, at) + text.substr(end);
}

// Every task file of `out` equals the baseline's, less time_s.
void CheckSame(const StudySpec& spec, const fs::path& baseline, const fs::path& out) {
  const ResultStore a(baseline.string(), spec), b(out.string(), spec);
  for (std::int64_t i = 0; i < spec.NumTasks(); ++i) {
    const std::string x = WithoutTime(tensegrity::ReadFile(a.TaskPath(i)));
    const std::string y = WithoutTime(tensegrity::ReadFile(b.TaskPath(i)));
    if (x != y) throw std::runtime_error("task " + std::to_string(i) + " differs in " + out.string());
  }
}

// Mean time of one WriteFileAtomically of `bytes` bytes: `count` files into a fresh `folder`.
double AtomicWriteUs(const fs::path& folder, std::size_t bytes, int count) {
  fs::create_directories(folder);
  const std::string contents(bytes, 'x');
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    tensegrity::WriteFileAtomically((folder / ("w" + std::to_string(i))).string(), contents);
  }
  const double us = 1e6 * std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / count;
  fs::remove_all(folder);
  return us;
}

std::string SelfPath() {
  return fs::read_symlink("/proc/self/exe").string();
}

// Runs the three configurations of the study `spec_text` under `root`; the measurements in
// order (the first is the baseline), after checking every configuration's task files against it.
std::vector<Measurement> RunConfigurations(const fs::path& root, const std::string& spec_text) {
  fs::create_directories(root);
  const std::string spec_file = (root / "spec.json").string();
  tensegrity::WriteFileAtomically(spec_file, spec_text);
  const StudySpec spec = LoadStudySpec(spec_file);
  std::vector<Measurement> results;
  auto run_here = [&](const std::string& name, int threads) {
    const fs::path folder = root / ("out_" + std::to_string(results.size()));
    std::ostringstream table;
    const double cpu_start = CpuSeconds(RUSAGE_SELF);
    const StudyRunReport report = RunStudy(
        {.spec_path = spec_file, .out = folder.string(), .threads = threads, .use_mpi = false,
         .quiet = true},
        table);
    if (report.exit_status != 0 || !report.summary.complete()) {
      throw std::runtime_error(name + ": the study did not complete");
    }
    const double cpu = CpuSeconds(RUSAGE_SELF) - cpu_start;
    results.push_back(FromSummary(name, threads, folder));
    results.back().cpu_s = cpu;
    return folder;
  };
  const fs::path baseline = run_here("1 process", 1);
  if (MpiCompiled() && std::system("command -v mpirun > /dev/null 2>&1") == 0) {
    const fs::path folder = root / "out_mpi";
    const std::string command = "mpirun --allow-run-as-root --oversubscribe -n 2 '" + SelfPath() +
                                "' --child --spec '" + spec_file + "' --out '" + folder.string() + "'";
    const double cpu_start = CpuSeconds(RUSAGE_CHILDREN);
    if (std::system(command.c_str()) != 0) throw std::runtime_error("failed: " + command);
    const double cpu = CpuSeconds(RUSAGE_CHILDREN) - cpu_start;
    CheckSame(spec, baseline, folder);
    results.push_back(FromSummary("2 processes (MPI)", 2, folder));
    results.back().cpu_s = cpu;
    if (results.back().tasks != spec.NumTasks()) throw std::runtime_error("2 processes: study incomplete");
  } else {
    std::cout << "(no MPI in this build or no mpirun: the 2-process run is skipped)\n";
  }
  CheckSame(spec, baseline, run_here("1 process, 2 threads", 2));
  return results;
}

// Prints the table of one study's configurations and returns its JSON rows.
json Report(const std::string& title, std::int64_t tasks, const std::vector<Measurement>& results) {
  const double t1 = results.front().wall_s;
  const double run1 = results.front().run_s;
  std::printf("%lld tasks (%s); results identical in every configuration\n",
              static_cast<long long>(tasks), title.c_str());
  std::printf("%-22s %8s %10s %10s %12s %14s %14s %12s %10s %10s %10s %10s\n", "configuration",
              "workers", "wall_s", "tasks/s", "efficiency", "task_us/task", "overhead_us",
              "cpu_us/task", "prepare_s", "run_s", "summary_s", "run_eff");
  json out = json::array();
  for (const Measurement& m : results) {
    const double efficiency = t1 / (m.workers * m.wall_s);
    const double run_efficiency = run1 / (m.workers * m.run_s);
    const double compute_us = 1e6 * m.task_time_s / static_cast<double>(m.tasks);
    const double overhead_us = 1e6 * (m.workers * m.wall_s - m.task_time_s) / static_cast<double>(m.tasks);
    const double cpu_us = 1e6 * m.cpu_s / static_cast<double>(m.tasks);
    std::printf("%-22s %8d %10.3f %10.0f %12.3f %14.1f %14.1f %12.1f %10.3f %10.3f %10.3f %10.3f\n",
                m.name.c_str(), m.workers, m.wall_s, static_cast<double>(m.tasks) / m.wall_s,
                efficiency, compute_us, overhead_us, cpu_us, m.prepare_s, m.run_s, m.summary_s,
                run_efficiency);
    out.push_back({{"configuration", m.name}, {"workers", m.workers}, {"wall_s", m.wall_s},
                   {"tasks_per_s", static_cast<double>(m.tasks) / m.wall_s},
                   {"efficiency", efficiency}, {"compute_us_per_task", compute_us},
                   {"overhead_us_per_task", overhead_us}, {"cpu_us_per_task", cpu_us},
                   {"prepare_s", m.prepare_s}, {"run_s", m.run_s}, {"summary_s", m.summary_s},
                   {"run_efficiency", run_efficiency}});
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::int64_t tasks = 10000, search_tasks = 200;
  std::string json_path, folder_arg, spec_path, out;
  bool child = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--tasks") tasks = std::stoll(value());
    else if (arg == "--search-tasks") search_tasks = std::stoll(value());
    else if (arg == "--json") json_path = value();
    else if (arg == "--folder") folder_arg = value();
    else if (arg == "--child") child = true;
    else if (arg == "--spec") spec_path = value();
    else if (arg == "--out") out = value();
    else {
      std::cerr << "usage: sweep_benchmark [--tasks N] [--search-tasks N] [--folder DIR] [--json FILE]\n";
      return 2;
    }
  }
  if (child) {  // one rank of the mpirun configuration
    std::ostringstream table;
    return RunStudy({.spec_path = spec_path, .out = out, .quiet = true}, table).exit_status;
  }
  if (tasks < 1 || search_tasks < 0) {
    std::cerr << "--tasks = " << tasks << ", --search-tasks = " << search_tasks
              << "; must be >= 1 and >= 0\n";
    return 2;
  }
  // Open MPI's own allocations are not ours to report under LeakSanitizer (sanitizer builds):
  // the mpirun children get detect_leaks=0 (set once, before any configuration runs).
  const char* asan = std::getenv("ASAN_OPTIONS");
  ::setenv("ASAN_OPTIONS", (std::string(asan ? asan : "") + (asan ? ":" : "") + "detect_leaks=0").c_str(), 1);
  const fs::path root = (folder_arg.empty() ? fs::temp_directory_path() : fs::path(folder_arg)) /
                        ("sweep_benchmark_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  int status = 0;
  double write_before_us = 0, write_after_us = 0;
  const std::size_t sample_bytes = 1900;  // about a task file of this study
  const int writes = static_cast<int>(std::min<std::int64_t>(200, tasks));
  std::vector<Measurement> cheap, searches;
  try {
    write_before_us = AtomicWriteUs(root / "writes_before", sample_bytes, writes);
    cheap = RunConfigurations(root / "cheap", Spec(tasks));
    if (search_tasks > 0) searches = RunConfigurations(root / "searches", SearchSpec(search_tasks));
    write_after_us = AtomicWriteUs(root / "writes_after", sample_bytes, writes);
  } catch (const std::exception& e) {
    std::cerr << "sweep_benchmark: " << e.what() << "\n";
    status = 1;
  }
  if (status == 0) {
    json report = {{"tasks", tasks}, {"search_tasks", search_tasks}};
    report["results"] = Report("six-strut DR solves, stiffness masses + back-step", tasks, cheap);
    if (!searches.empty()) {
      report["search_results"] =
          Report("searches: evolution 2 x 20, DR with kinetic damping", search_tasks, searches);
    }
    std::printf("one atomic write of %zu bytes into %s (temporary file, fsync, rename, directory "
                "fsync): %.1f us before the runs, %.1f us after\n",
                sample_bytes, root.parent_path().c_str(), write_before_us, write_after_us);
    report["atomic_write_us_before"] = write_before_us;
    report["atomic_write_us_after"] = write_after_us;
    if (!json_path.empty()) tensegrity::WriteFileAtomically(json_path, report.dump(2) + "\n");
  }
  fs::remove_all(root);
  return status;
}
