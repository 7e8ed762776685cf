#include "study/study_runner.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "formfind/atomic_file.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "study/result_store.h"

namespace tensegrity::study {
namespace {

namespace fs = std::filesystem;

// A fresh folder under the test's temporary directory.
fs::path TempFolder(const std::string& name) {
  const fs::path path = fs::temp_directory_path() /
                        ("tensegrity_study_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(path);
  fs::create_directories(path);
  return path;
}

std::string WriteSpec(const fs::path& folder, const std::string& text) {
  const std::string path = (folder / "spec.json").string();
  WriteFileAtomically(path, text);
  return path;
}

// A result file without its wall time: what must be bit-identical between runs.
std::string WithoutTime(const std::string& text) {
  return std::regex_replace(text, std::regex("\"time_s\":[^,}]*"), "");
}

// summary.csv without its last column (time_s).
std::string CsvWithoutTime(const std::string& csv) {
  return std::regex_replace(csv, std::regex(",[^,\n]*\n"), "\n");
}


StudyRunReport RunFor(const std::string& spec, const fs::path& out, int threads,
                   std::int64_t max_tasks = std::numeric_limits<std::int64_t>::max()) {
  std::ostringstream table;
  return RunStudy({.spec_path = spec, .out = out.string(), .threads = threads,
                   .max_tasks = max_tasks, .use_mpi = false, .quiet = true},
                  table);
}

constexpr const char* kSolveStudy = R"({
  "name": "test", "seed": 3,
  "solver": {"mass_scheme": "stiffness", "back_step": true},
  "grid": {"stiffness": [400, 450]},
  "monte_carlo": {"samples": 3, "random_forces": [0, 20]}
})";

TEST(StudyTask, SolveTaskEqualsADirectSolveOfTheSameStructureAndForces) {
  const StudySpec spec = ParseStudySpec(R"({"grid": {"stiffness": [300]}, "forces": 2.5})", "s.json");
  const StudyContext context = StudyContext::Make(spec);
  const TaskSpec task = ExpandTask(spec, 0, context.base->num_cables());
  const TaskResult result = ExecuteTask(context, task);
  ASSERT_EQ(result.status, "converged") << result.message;

  const Structure ball = SixStrutBall({.stiffness = 300.0});
  const EquilibriumResult direct = DynamicRelaxation(DynamicRelaxationOptions{}).Solve(ball, Eigen::VectorXd::Constant(24, 2.5));
  ASSERT_TRUE(direct.converged());
  EXPECT_EQ(result.score, Evaluate(ball, direct.positions).score);
  EXPECT_EQ(result.iterations, direct.iterations);
}

TEST(StudyTask, RodLengthScalesTheStartShapeLikeTheBuiltInBall) {
  const StudySpec spec = ParseStudySpec(R"({"grid": {"rod_length": [1.38], "rod_mass": [2], "rod_radius": [0.01], "rest_length": [0.5]}})", "s.json");
  const StudyContext context = StudyContext::Make(spec);
  const Structure structure = TaskStructure(context, ExpandTask(spec, 0, 24));
  const Structure reference = SixStrutBall({.rod_length = 1.38, .rest_length = 0.5, .rod_mass = 2.0,
                                            .rod_radius = 0.01});
  EXPECT_LT((structure.initial_positions() - reference.initial_positions()).cwiseAbs().maxCoeff(), 1e-12);
  for (int r = 0; r < structure.num_rods(); ++r) {
    EXPECT_EQ(structure.rod(r).length, 1.38);
    EXPECT_EQ(structure.rod(r).mass, 2.0);
    EXPECT_EQ(structure.rod(r).radius, 0.01);
  }
  for (const Cable& cable : structure.cables()) EXPECT_EQ(cable.rest_length, 0.5);
}

TEST(StudyTask, RefusesForcesOfTheWrongLengthForTheModel) {
  const StudySpec spec = ParseStudySpec(R"({"forces": [1, 2, 3]})", "s.json");
  EXPECT_THROW(StudyContext::Make(spec), std::invalid_argument);
}

TEST(ResultStore, ResultRoundTripsBitForBitAndPartialOrForeignFilesCountAsPending) {
  const fs::path folder = TempFolder("store");
  const StudySpec spec = ParseStudySpec(R"({"grid": {"force": [0, 1, 2]}})", "s.json");
  const ResultStore store((folder / "out").string(), spec);
  store.Prepare();
  TaskResult result{.index = 1, .seed = 99, .parameters = {{"force", 1.0}}, .status = "converged",
                    .score = 0.1 + 0.2, .iterations = 12, .evaluations = 1, .time_s = 1e-3};
  store.Write(result);
  const auto read = store.Read(1);
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(read->score, result.score);
  EXPECT_EQ(read->seed, 99u);
  EXPECT_EQ(store.PendingTasks(), (std::vector<std::int64_t>{0, 2}));
  // A partial file (a write cut short by a crash, were it not atomic) is not a result.
  const std::string full = ReadFile(store.TaskPath(1));
  WriteFileAtomically(store.TaskPath(1), full.substr(0, full.size() / 2));
  EXPECT_FALSE(store.Read(1).has_value());
  // A result of another study in the same place is not one either.
  const ResultStore other((folder / "out").string(), ParseStudySpec(R"({"grid": {"force": [5, 1, 2]}})", "s.json"));
  other.Write(result);
  EXPECT_FALSE(store.Read(1).has_value());
  EXPECT_EQ(store.PendingTasks().size(), 3u);
}

TEST(ResultStore, RefusesAChangedSpecNamingTheItemAndLeavesStudyJsonAlone) {
  const fs::path folder = TempFolder("changed");
  ResultStore((folder / "out").string(), ParseStudySpec(R"({"grid": {"force": [0, 1]}})", "s.json")).Prepare();
  const std::string before = ReadFile((folder / "out" / "study.json").string());
  const ResultStore changed((folder / "out").string(), ParseStudySpec(R"({"grid": {"force": [0, 2]}})", "s.json"));
  try {
    changed.Prepare();
    FAIL() << "a changed spec was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("study spec changed"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("grid"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadFile((folder / "out" / "study.json").string()), before);
}

TEST(StudyRunner, TaskResultsAreIdenticalOnOneAndTwoThreads) {
  const fs::path folder = TempFolder("threads");
  const std::string spec = WriteSpec(folder, kSolveStudy);
  const StudyRunReport one = RunFor(spec, folder / "one", 1);
  const StudyRunReport two = RunFor(spec, folder / "two", 2);
  ASSERT_EQ(one.exit_status, 0);
  ASSERT_EQ(two.exit_status, 0);
  ASSERT_EQ(one.summary.tasks.size(), 6u);
  EXPECT_EQ(one.summary.status_counts.at("converged"), 6);
  for (int i = 0; i < 6; ++i) {
    const std::string name = "tasks/task-00000" + std::to_string(i) + ".json";
    EXPECT_EQ(WithoutTime(ReadFile((folder / "one" / name).string())),
              WithoutTime(ReadFile((folder / "two" / name).string())));
  }
  EXPECT_EQ(CsvWithoutTime(ReadFile((folder / "one" / "summary.csv").string())),
            CsvWithoutTime(ReadFile((folder / "two" / "summary.csv").string())));
}

TEST(StudyRunner, ResumedStudyAfterAStopAndLostFilesHasTheSameSummary) {
  const fs::path folder = TempFolder("resume");
  const std::string spec = WriteSpec(folder, kSolveStudy);
  const StudyRunReport full = RunFor(spec, folder / "full", 1);
  ASSERT_EQ(full.exit_status, 0);

  // Stopped after 2 tasks (as a killed job would be), then resumed.
  const StudyRunReport partial = RunFor(spec, folder / "resumed", 2, /*max_tasks=*/2);
  EXPECT_EQ(partial.exit_status, 3);
  EXPECT_EQ(partial.summary.tasks.size(), 2u);
  EXPECT_EQ(partial.summary.status_counts.at("missing"), 4);
  // A node lost one file and left another half-written.
  fs::remove(folder / "resumed" / "tasks" / "task-000001.json");
  WriteFileAtomically((folder / "resumed" / "tasks" / "task-000000.json").string(), "{\"index\": 0, ");
  const StudyRunReport resumed = RunFor(spec, folder / "resumed", 1);
  EXPECT_EQ(resumed.exit_status, 0);
  EXPECT_EQ(resumed.summary.ran, 6);
  const StudyRunReport again = RunFor(spec, folder / "resumed", 1);
  EXPECT_EQ(again.summary.ran, 0);
  EXPECT_EQ(again.summary.skipped, 6);
  EXPECT_EQ(CsvWithoutTime(ReadFile((folder / "full" / "summary.csv").string())),
            CsvWithoutTime(ReadFile((folder / "resumed" / "summary.csv").string())));
}

TEST(StudyRunner, SearchTasksUseTheirDerivedSeedsWhateverTheThreadCount) {
  const fs::path folder = TempFolder("search");
  const std::string spec = WriteSpec(folder, R"({"task": "search", "seed": 5,
      "solver": {"mass_scheme": "stiffness", "back_step": true},
      "search": {"strategy": "evolution", "generations": 2, "samples": 4},
      "grid": {"stiffness": [450, 500]}})");
  const StudyRunReport one = RunFor(spec, folder / "one", 1);
  const StudyRunReport two = RunFor(spec, folder / "two", 2);
  ASSERT_EQ(one.summary.tasks.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(one.summary.tasks[i].seed, DeriveTaskSeed(5, i));
    EXPECT_EQ(one.summary.tasks[i].evaluations, 8);
    EXPECT_EQ(one.summary.tasks[i].score, two.summary.tasks[i].score);
    EXPECT_EQ(one.summary.tasks[i].details, two.summary.tasks[i].details);
    const std::string name = "tasks/task-00000" + std::to_string(i) + ".json";
    EXPECT_EQ(WithoutTime(ReadFile((folder / "one" / name).string())),
              WithoutTime(ReadFile((folder / "two" / name).string())));
  }
}

TEST(StudyRunner, RefusesABadSpecWithoutCreatingTheOutputFolder) {
  const fs::path folder = TempFolder("bad");
  const std::string spec = WriteSpec(folder, R"({"grid": {"rod_mass": [0]}})");
  EXPECT_THROW(RunFor(spec, folder / "out", 1), std::invalid_argument);
  EXPECT_FALSE(fs::exists(folder / "out"));
}

}  // namespace
}  // namespace tensegrity::study
