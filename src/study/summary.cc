#include "study/summary.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <sstream>

namespace tensegrity::study {
namespace {

using nlohmann::json;

std::string Format(double value, const char* format = "%.17g") {
  if (!std::isfinite(value)) return "";
  char text[40];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

}  // namespace

StudySummary Summarize(const StudySpec& spec, std::vector<TaskResult> results) {
  StudySummary summary;
  for (const GridAxis& axis : spec.grid) summary.parameters.push_back(axis.parameter);
  for (const UniformRange& range : spec.monte_carlo) summary.parameters.push_back(range.parameter);
  summary.total_tasks = spec.NumTasks();
  summary.tasks = std::move(results);
  double sum = 0.0;
  int ok = 0;
  for (const TaskResult& task : summary.tasks) {
    ++summary.status_counts[task.status];
    summary.evaluations += task.evaluations;
    if (std::isfinite(task.time_s)) summary.task_time_s += task.time_s;
    if (task.ok() && std::isfinite(task.score)) {
      summary.score_min = ok == 0 ? task.score : std::min(summary.score_min, task.score);
      summary.score_max = ok == 0 ? task.score : std::max(summary.score_max, task.score);
      sum += task.score;
      ++ok;
    }
  }
  if (ok > 0) summary.score_mean = sum / ok;
  const std::int64_t missing = summary.total_tasks - static_cast<std::int64_t>(summary.tasks.size());
  if (missing > 0) summary.status_counts["missing"] = static_cast<int>(missing);
  return summary;
}

std::string SummaryCsv(const StudySummary& summary) {
  std::ostringstream out;
  out << "index";
  for (const std::string& name : summary.parameters) out << "," << name;
  out << ",seed,status,score,iterations,evaluations,time_s\n";
  for (const TaskResult& task : summary.tasks) {
    out << task.index;
    for (const std::string& name : summary.parameters) {
      const auto it = task.parameters.find(name);
      out << "," << (it == task.parameters.end() ? "" : Format(it->second));
    }
    out << "," << task.seed << "," << task.status << "," << Format(task.score) << ","
        << task.iterations << "," << task.evaluations << "," << Format(task.time_s, "%.6g") << "\n";
  }
  return out.str();
}

json SummaryJson(const StudySummary& summary) {
  json tasks = json::array();
  for (const TaskResult& task : summary.tasks) {
    json parameters = json::object();
    for (const auto& [name, value] : task.parameters) parameters[name] = value;
    tasks.push_back({{"index", task.index},
                     {"parameters", parameters},
                     {"seed", task.seed},
                     {"status", task.status},
                     {"score", JsonNumber(task.score)},
                     {"iterations", task.iterations},
                     {"evaluations", task.evaluations},
                     {"time_s", JsonNumber(task.time_s)}});
  }
  json counts = json::object();
  for (const auto& [status, count] : summary.status_counts) counts[status] = count;
  const double n = static_cast<double>(std::max<std::size_t>(summary.tasks.size(), 1));
  return {{"tasks", tasks},
          {"aggregates",
           {{"total_tasks", summary.total_tasks},
            {"complete_tasks", summary.tasks.size()},
            {"status_counts", counts},
            {"score_min", JsonNumber(summary.score_min)},
            {"score_mean", JsonNumber(summary.score_mean)},
            {"score_max", JsonNumber(summary.score_max)},
            {"evaluations", summary.evaluations}}},
          {"timing",
           {{"task_time_s", summary.task_time_s},
            {"mean_task_time_s", summary.task_time_s / n},
            {"wall_time_s", JsonNumber(summary.wall_time_s)},
            {"prepare_time_s", JsonNumber(summary.prepare_time_s)},
            {"run_time_s", JsonNumber(summary.run_time_s)},
            {"summary_time_s", JsonNumber(summary.summary_time_s)},
            {"ran", summary.ran},
            {"skipped", summary.skipped},
            {"processes", summary.processes},
            {"threads", summary.threads}}}};
}

void PrintSummary(const StudySummary& summary, std::ostream& out, int max_rows) {
  out << std::left << std::setw(8) << "index";
  for (const std::string& name : summary.parameters) out << std::setw(13) << name;
  out << std::setw(21) << "seed" << std::setw(19) << "status" << std::setw(13) << "score"
      << std::setw(11) << "iterations" << "time_s\n";
  int row = 0;
  for (const TaskResult& task : summary.tasks) {
    if (row++ == max_rows) break;
    out << std::setw(8) << task.index;
    for (const std::string& name : summary.parameters) {
      const auto it = task.parameters.find(name);
      out << std::setw(13) << (it == task.parameters.end() ? "" : Format(it->second, "%.6g"));
    }
    out << std::setw(21) << task.seed << std::setw(19) << task.status << std::setw(13)
        << (std::isfinite(task.score) ? Format(task.score, "%.6f") : "-") << std::setw(11)
        << task.iterations << Format(task.time_s, "%.4g") << "\n";
  }
  if (static_cast<int>(summary.tasks.size()) > max_rows) {
    out << "... " << summary.tasks.size() - max_rows << " more rows in summary.csv\n";
  }
  out << summary.tasks.size() << " of " << summary.total_tasks << " tasks have a result:";
  for (const auto& [status, count] : summary.status_counts) out << " " << status << " " << count;
  out << "\nscore over converged/found tasks: min " << Format(summary.score_min, "%.6f") << " m, mean "
      << Format(summary.score_mean, "%.6f") << " m, max " << Format(summary.score_max, "%.6f")
      << " m; " << summary.evaluations << " equilibrium solves\n";
  out << "this run: " << summary.ran << " tasks run, " << summary.skipped << " already done; "
      << summary.processes << " process(es) x " << summary.threads << " thread(s); wall "
      << Format(summary.wall_time_s, "%.3f") << " s, task time " << Format(summary.task_time_s, "%.3f")
      << " s in all\n";
}

}  // namespace tensegrity::study
