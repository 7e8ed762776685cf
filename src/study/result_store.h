// The study's output folder: study.json (the canonical spec it was started with) and one result
// file per task, tasks/task-NNNNNN.json, each written atomically.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "study/study_spec.h"
#include "study/task.h"

namespace tensegrity::study {

class ResultStore {
 public:
  // `folder`: the output folder (created by Prepare); `spec`: the study it holds.
  ResultStore(std::string folder, const StudySpec& spec);

  // Creates the folder and tasks/ and writes study.json, or, when study.json exists, checks that
  // it records the same study. Throws std::invalid_argument naming the folder and the first
  // top-level item that differs ("study spec changed: 'grid' was ... now ...") when the spec
  // changed, or when study.json is not a study record; nothing is written then.
  // Throws std::runtime_error when the folder cannot be created or written.
  void Prepare() const;

  // tasks/task-<index, 6 digits or more>.json inside the folder.
  std::string TaskPath(std::int64_t index) const;

  // The complete result of task `index` of this study, or nullopt when its file is missing,
  // partial, unreadable or belongs to another study.
  std::optional<TaskResult> Read(std::int64_t index) const;

  // Writes the result file of `result.index` atomically (WriteFileAtomically). Throws
  // std::runtime_error when it cannot be written.
  void Write(const TaskResult& result) const;

  // The indices in [0, NumTasks()) without a complete result, ascending.
  std::vector<std::int64_t> PendingTasks() const;

  // Every complete result, ascending by index (missing tasks are left out).
  std::vector<TaskResult> ReadAll() const;

  // The same as ReadAll() where `known` (results of this study, ascending by index, e.g. those
  // this run wrote) replaces reading those tasks' files: only the other tasks' files are read.
  std::vector<TaskResult> ReadAllExcept(std::vector<TaskResult> known) const;

  const std::string& folder() const { return folder_; }
  const std::string& hash() const { return hash_; }

 private:
  std::string folder_;
  StudySpec spec_;
  std::string hash_;
};

}  // namespace tensegrity::study
