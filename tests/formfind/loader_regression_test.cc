// Regression tests for the loader crashes found while fuzzing them (tests/fuzz/, scripts/fuzz.sh;
// each reproduced by a fuzz target before it was fixed), and a replay of every stored fuzz input
// (tests/data/fuzz_regressions/<loader>/). The contract: for any input
// LoadNtrtYamlString, ModelFromJson and ForcesFromJson return a valid result or throw
// std::invalid_argument or std::runtime_error; they never crash, hang or throw anything else.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "formfind/model_json.h"
#include "common/invalid_argument.h"
#include "formfind/ntrt_yaml.h"

namespace tensegrity {
namespace {

namespace fs = std::filesystem;

// Runs `load`; returns "" when it returned normally, else the message of the std::invalid_argument
// or std::runtime_error it threw. Any other exception is a test failure.
std::string LoadOrRefusal(const std::function<void()>& load, const std::string& what) {
  try {
    load();
    return "";
  } catch (const std::invalid_argument& e) {
    return e.what();
  } catch (const std::runtime_error& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": threw an exception outside the contract: " << e.what();
  } catch (...) {
    ADD_FAILURE() << what << ": threw a non-std exception";
  }
  return "<other exception>";
}

// The message of the std::invalid_argument that `load` throws ("" and a failure otherwise).
using testing::InvalidArgumentMessage;

std::string Nested(char open, char close, int depth, const std::string& inner = "") {
  return std::string(depth, open) + inner + std::string(depth, close);
}

// Deep enough to overflow an 8 MiB stack in a function that recurses once per level (nlohmann's
// dump() did at 100000 levels in a Release build).
constexpr int kDeep = 200000;

const char* kModelHead = R"({"format": "tensegrity-model", "version": 1, )";
const char* kModelTail =
    R"(, "rods": [[0, 1]], "cables": [], "rest_lengths": [], "stiffness": []})";

// ---- Stack overflow (fuzz_model_json, fuzz_forces_json): messages described values with dump() --

TEST(LoaderRegression, RefusesDeeplyNestedJsonTopLevelWithoutStackOverflow) {
  const std::string text = Nested('[', ']', kDeep);
  const std::string message = InvalidArgumentMessage([&] { ModelFromJson(text, "deep.json"); });
  EXPECT_NE(message.find("model file 'deep.json': the top level is [[[["), std::string::npos)
      << message;
  EXPECT_NE(message.find("... (array); must be an object"), std::string::npos) << message;
  EXPECT_LT(message.size(), 200u) << "the value is shortened in the message";
  const std::string forces = InvalidArgumentMessage([&] { ForcesFromJson(text, -1, "deep.json"); });
  EXPECT_NE(forces.find("forces file 'deep.json': the top level is [[[["), std::string::npos)
      << forces;
}

TEST(LoaderRegression, RefusesDeeplyNestedNodeWithoutStackOverflow) {
  const std::string text = std::string(kModelHead) + R"("nodes": [[0, 0, 0], )" +
                           Nested('[', ']', kDeep) + "]" + kModelTail;
  const std::string message = InvalidArgumentMessage([&] { ModelFromJson(text, "deep.json"); });
  EXPECT_NE(message.find("key 'nodes', index 1: [[[["), std::string::npos) << message;
  EXPECT_NE(message.find("must be [x, y, z]"), std::string::npos) << message;
}

TEST(LoaderRegression, RefusesDeeplyNestedObjectsInForcesWithoutStackOverflow) {
  std::string objects;
  for (int i = 0; i < kDeep / 4; ++i) objects += "{\"a\":";
  objects += "1" + std::string(kDeep / 4, '}');
  const std::string message = InvalidArgumentMessage(
      [&] { ForcesFromJson("{\"forces\": [" + objects + "]}", -1, "deep.json"); });
  EXPECT_NE(message.find("key 'forces', index 0: {\"a\":{\"a\":"), std::string::npos) << message;
  EXPECT_NE(message.find("... (object); must be a number (N)"), std::string::npos) << message;
  const std::string list = InvalidArgumentMessage(
      [&] { ForcesFromJson("{\"forces\": " + Nested('[', ']', kDeep) + "}", -1, "deep.json"); });
  EXPECT_NE(list.find("key 'forces', index 0: [[[["), std::string::npos) << list;
}

TEST(LoaderRegression, DescribesShortValuesInFullAndLongOnesByTheirStart) {
  // The shortened description is the start of the compact JSON text: nested values, keys in
  // order, escapes, and a cut after 37 characters for anything longer than 40.
  const std::string short_value = InvalidArgumentMessage(
      [] { ForcesFromJson(R"({"forces": [{"b": [1, 2.5], "a": "x\"y"}]})", -1, "f.json"); });
  EXPECT_NE(short_value.find(R"(index 0: {"a":"x\"y","b":[1,2.5]} (object); must be)"),
            std::string::npos)
      << short_value;
  std::string many = "[";
  for (int i = 0; i < 100000; ++i) many += (i ? ",1" : "1");
  many += "]";
  const std::string long_value = InvalidArgumentMessage([&] { ModelFromJson(many, "m.json"); });
  EXPECT_NE(long_value.find("the top level is [1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,... (array)"),
            std::string::npos)
      << long_value;
}

// ---- Deep nesting in YAML: yaml-cpp's depth limit must surface as std::invalid_argument ---------

TEST(LoaderRegression, RefusesDeeplyNestedYamlWithoutStackOverflow) {
  // yaml-cpp 0.7 refuses nesting deeper than about 500 levels (its guard against stack
  // overflow); 20000 is far beyond it.
  constexpr int kDeepYaml = 20000;
  for (const std::string& text :
       {Nested('[', ']', kDeepYaml), Nested('{', '}', kDeepYaml),
        "nodes:\n  a: " + Nested('[', ']', kDeepYaml) + "\npair_groups: {}\nbuilders: {}\n"}) {
    const std::string message =
        InvalidArgumentMessage([&] { LoadNtrtYamlString(text, {}, "deep.yaml"); });
    EXPECT_EQ(message.rfind("NTRT file 'deep.yaml'", 0), 0u) << message.substr(0, 200);
  }
}

// ---- fuzz_ntrt_yaml's round trip: a node name of raw bytes that are not UTF-8 loaded, and then
// ---- ModelToJson threw nlohmann's type_error (outside the contract of every caller) ----------

// A valid two-rod NTRT file whose first node is called `name` (raw bytes, unquoted).
std::string TwoRodYaml(const std::string& name) {
  return "nodes:\n  " + name +
         ": [0, 0, 0]\n  n1: [0, 10, 0]\n  n2: [5, 0, 0]\n  n3: [5, 10, 0]\n" +
         "pair_groups:\n  rod:\n    - [" + name + ", n1]\n    - [n2, n3]\n  string:\n    - [" +
         name + ", n2]\n    - [n1, n3]\n" +
         "builders:\n  rod:\n    class: tgRodInfo\n    parameters: {density: 2.0, radius: 0.1}\n"
         "  string:\n    class: tgBasicActuatorInfo\n    parameters: {stiffness: 100, pretension: "
         "10}\n";
}

TEST(LoaderRegression, RefusesNtrtNodeNamesThatAreNotUtf8) {
  for (const std::string& name : {std::string("\xff\xfe"),
                                  std::string("a\xc0\xaf"
                                              "b"),                 // stray, overlong
                                  std::string("\xed\xa0\x80"),      // a surrogate
                                  std::string("\xf4\x90\x80\x80"),  // above U+10FFFF
                                  std::string("x\xe2\x82")}) {      // cut short
    const std::string message =
        InvalidArgumentMessage([&] { LoadNtrtYamlString(TwoRodYaml(name), {}, "u.yaml"); });
    EXPECT_NE(message.find("NTRT file 'u.yaml', line 2: node name"), std::string::npos) << message;
    EXPECT_NE(message.find("is not valid UTF-8; node names must be UTF-8 text"), std::string::npos)
        << message;
  }
}

TEST(LoaderRegression, LoadsNtrtNodeNamesInUtf8AndWritesThemToJsonExactly) {
  // The edges of the well-formed ranges: U+00FF, U+07FF, U+D7FF (below the surrogates), U+E000,
  // U+FFFF, U+10000 and U+10FFFF (the last code point), each accepted by the loader and by the
  // JSON writer alike.
  for (const std::string& name :
       {std::string("\xc3\xbf"), std::string("\xdf\xbf"), std::string("\xed\x9f\xbf"),
        std::string("\xee\x80\x80"), std::string("\xef\xbf\xbf"), std::string("\xf0\x90\x80\x80"),
        std::string("\xf4\x8f\xbf\xbf")}) {
    const Structure s = LoadNtrtYamlString(TwoRodYaml(name), {}, "u.yaml");
    ASSERT_EQ(s.node_names().front(), name);
    const Structure again = ModelFromJson(ModelToJson(s), "u.json");
    EXPECT_EQ(again.node_names(), s.node_names());
  }
}

TEST(LoaderRegression, ModelToJsonRefusesNodeNameThatIsNotUtf8WithInvalidArgument) {
  Positions x(3, 2);
  x << 0, 1, 0, 0, 0, 0;
  const Structure s({"\xff", "b"}, x, {{.node_a = 0, .node_b = 1, .length = 1.0}}, {});
  const std::string message = InvalidArgumentMessage([&] { ModelToJson(s); });
  EXPECT_NE(message.find("a node name cannot be written to JSON: invalid UTF-8 byte"),
            std::string::npos)
      << message;
}

// ---- Every stored fuzz input, replayed
// -----------------------------------------------------------

std::vector<fs::path> StoredInputs(const std::string& loader) {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(TENSEGRITY_TEST_DATA_DIR) / "fuzz_regressions" / loader;
  if (!fs::is_directory(dir)) return files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string Contents(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(LoaderRegression, StoredFuzzInputsLoadOrAreRefusedWithinTheContract) {
  int replayed = 0;
  for (const fs::path& file : StoredInputs("ntrt_yaml")) {
    const std::string text = Contents(file);
    for (const NtrtLoadOptions& options :
         {NtrtLoadOptions{}, NtrtLoadOptions{.length_scale = 1e-300, .y_up_to_z_up = false},
          NtrtLoadOptions{.length_scale = 0.1,
          .stiffness = 0.0,
          .pretension = 0.0,
          .rod_mass = 2.0,
          .rod_radius = 0.0}}) {
      std::string message = LoadOrRefusal(
          [&] {
            const Structure s = LoadNtrtYamlString(text, options, file.filename().string());
            ModelFromJson(ModelToJson(s), "round trip");  // must not throw for a loaded structure
          },
          file.string());
      EXPECT_EQ(message.find("round trip"), std::string::npos) << file << ": " << message;
    }
    ++replayed;
  }
  for (const fs::path& file : StoredInputs("model_json")) {
    const std::string message = LoadOrRefusal(
        [&] {
          ModelFromJson(ModelToJson(ModelFromJson(Contents(file), file.filename().string())),
                        "round trip");
        },
        file.string());
    EXPECT_EQ(message.find("round trip"), std::string::npos) << file << ": " << message;
    ++replayed;
  }
  for (const fs::path& file : StoredInputs("forces_json")) {
    const std::string text = Contents(file);
    for (int expected_size : {-1, 0, 24}) {
      LoadOrRefusal([&] { ForcesFromJson(text, expected_size, file.filename().string()); },
                    file.string());
    }
    ++replayed;
  }
  EXPECT_GE(replayed, 1) << "no stored inputs under " << TENSEGRITY_TEST_DATA_DIR
                         << "/fuzz_regressions";
  RecordProperty("replayed", replayed);
}

}  // namespace
}  // namespace tensegrity
