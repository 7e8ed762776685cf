#include "study/result_store.h"

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <unordered_set>

#include "formfind/atomic_file.h"

namespace tensegrity::study {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

}  // namespace

ResultStore::ResultStore(std::string folder, const StudySpec& spec)
    : folder_(std::move(folder)), spec_(spec), hash_(spec.Hash()) {}

void ResultStore::Prepare() const {
  const fs::path study_file = fs::path(folder_) / "study.json";
  const json canonical = spec_.Canonical();
  if (fs::exists(study_file)) {
    json recorded;
    try {
      recorded = json::parse(ReadFile(study_file.string()));
    } catch (const json::exception& e) {
      throw std::invalid_argument(study_file.string() + " is not a study record (" + e.what() +
                                  "); use another output folder");
    }
    if (!recorded.is_object() || !recorded.contains("spec")) {
      throw std::invalid_argument(study_file.string() +
                                  " is not a study record (no 'spec'); use another output folder");
    }
    const json& before = recorded["spec"];
    if (before != canonical) {
      std::string key = "(the whole spec)";
      std::string was = before.dump(), now = canonical.dump();
      for (auto it = canonical.begin(); it != canonical.end(); ++it) {
        if (!before.contains(it.key()) || before[it.key()] != it.value()) {
          key = it.key();
          was = before.contains(key) ? before[key].dump() : "absent";
          now = it.value().dump();
          break;
        }
      }
      throw std::invalid_argument("study spec changed: the study in " + folder_ + " was started with " +
                                  key + " = " + was + ", this spec has " + now +
                                  "; a resumed study must have the same spec (use another output "
                                  "folder for a new study)");
    }
    fs::create_directories(fs::path(folder_) / "tasks");
    return;
  }
  std::error_code error;
  fs::create_directories(fs::path(folder_) / "tasks", error);
  if (error) {
    throw std::runtime_error("cannot create the output folder " + folder_ + ": " + error.message());
  }
  const json record = {{"spec", canonical}, {"hash", hash_}, {"tasks", spec_.NumTasks()}};
  WriteFileAtomically(study_file.string(), record.dump(2) + "\n");
}

std::string ResultStore::TaskPath(std::int64_t index) const {
  char name[40];
  std::snprintf(name, sizeof name, "task-%06lld.json", static_cast<long long>(index));
  return (fs::path(folder_) / "tasks" / name).string();
}

std::optional<TaskResult> ResultStore::Read(std::int64_t index) const {
  std::string text;
  try {
    text = ReadFile(TaskPath(index));
  } catch (const std::runtime_error&) {
    return std::nullopt;
  }
  const json document = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (document.is_discarded()) return std::nullopt;
  return TaskResultFromJson(document, hash_, index);
}

void ResultStore::Write(const TaskResult& result) const {
  WriteFileAtomically(TaskPath(result.index), TaskResultJson(result, hash_).dump() + "\n");
}

std::vector<std::int64_t> ResultStore::PendingTasks() const {
  // One directory listing, then only the files that exist are read.
  std::unordered_set<std::string> present;
  std::error_code error;
  for (fs::directory_iterator it(fs::path(folder_) / "tasks", error), end; !error && it != end;
       it.increment(error)) {
    present.insert(it->path().filename().string());
  }
  std::vector<std::int64_t> pending;
  const std::int64_t n = spec_.NumTasks();
  for (std::int64_t i = 0; i < n; ++i) {
    if (!present.count(fs::path(TaskPath(i)).filename().string()) || !Read(i)) pending.push_back(i);
  }
  return pending;
}

std::vector<TaskResult> ResultStore::ReadAll() const { return ReadAllExcept({}); }

std::vector<TaskResult> ResultStore::ReadAllExcept(std::vector<TaskResult> known) const {
  std::vector<TaskResult> results;
  results.reserve(known.size());
  const std::int64_t n = spec_.NumTasks();
  std::size_t next = 0;  // the first entry of `known` not yet placed
  for (std::int64_t i = 0; i < n; ++i) {
    while (next < known.size() && known[next].index < i) ++next;  // out of range or repeated
    if (next < known.size() && known[next].index == i) {
      results.push_back(std::move(known[next++]));
    } else if (auto result = Read(i)) {
      results.push_back(std::move(*result));
    }
  }
  return results;
}

}  // namespace tensegrity::study
