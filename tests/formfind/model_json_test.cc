#include "formfind/model_json.h"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/invalid_argument.h"
#include "formfind/atomic_file.h"
#include "formfind/ntrt_yaml.h"

namespace tensegrity {
namespace {

namespace fs = std::filesystem;

std::string BadFile(const std::string& name) { return std::string(TENSEGRITY_TEST_DATA_DIR) + "/bad/" + name; }

// A fresh directory under the system temporary directory, removed with its contents at the end.
class ScratchDirectory {
 public:
  ScratchDirectory() {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            ("tensegrity_model_json_" + std::string(test->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDirectory() { fs::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

bool SameBits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

// Exact equality of everything a Structure holds, doubles compared bit for bit.
void ExpectIdentical(const Structure& a, const Structure& b) {
  ASSERT_EQ(a.num_nodes(), b.num_nodes());
  ASSERT_EQ(a.num_rods(), b.num_rods());
  ASSERT_EQ(a.num_cables(), b.num_cables());
  EXPECT_EQ(a.node_names(), b.node_names());
  for (int i = 0; i < a.num_nodes(); ++i) {
    for (int d = 0; d < 3; ++d) {
      EXPECT_TRUE(SameBits(a.initial_positions()(d, i), b.initial_positions()(d, i)))
          << "node " << i << " coordinate " << d << ": " << a.initial_positions()(d, i) << " vs "
          << b.initial_positions()(d, i);
    }
  }
  for (int r = 0; r < a.num_rods(); ++r) {
    EXPECT_EQ(a.rod(r).node_a, b.rod(r).node_a);
    EXPECT_EQ(a.rod(r).node_b, b.rod(r).node_b);
    EXPECT_TRUE(SameBits(a.rod(r).length, b.rod(r).length)) << a.RodLabel(r);
    EXPECT_TRUE(SameBits(a.rod(r).mass, b.rod(r).mass)) << a.RodLabel(r);
    EXPECT_TRUE(SameBits(a.rod(r).radius, b.rod(r).radius)) << a.RodLabel(r);
  }
  for (int c = 0; c < a.num_cables(); ++c) {
    EXPECT_EQ(a.cable(c).node_a, b.cable(c).node_a);
    EXPECT_EQ(a.cable(c).node_b, b.cable(c).node_b);
    EXPECT_TRUE(SameBits(a.cable(c).rest_length, b.cable(c).rest_length)) << a.CableLabel(c);
    EXPECT_TRUE(SameBits(a.cable(c).stiffness, b.cable(c).stiffness)) << a.CableLabel(c);
  }
}

// Two rods along z with awkward doubles: values with no short decimal form, a subnormal, huge
// and tiny magnitudes, a negative zero.
Structure AwkwardStructure() {
  Positions x(3, 4);
  x.col(0) << 0.1 + 0.2, -0.0, 1.0 / 3.0;
  x.col(1) << 0.1 + 0.2, 5e-324, 1.0 / 3.0 + std::sqrt(2.0);
  x.col(2) << M_PI, std::nextafter(1.0, 2.0), 1e-300;
  x.col(3) << M_PI, std::nextafter(1.0, 2.0), 1e-300 + std::exp(1.0);
  std::vector<Rod> rods = {{.node_a = 0, .node_b = 1, .length = std::sqrt(2.0), .mass = 1.0 / 7.0, .radius = 0.0},
                           {.node_a = 2, .node_b = 3, .length = std::exp(1.0), .mass = 1e300, .radius = 1e-310}};
  std::vector<Cable> cables = {{.node_a = 0, .node_b = 2, .rest_length = 0.1 * 3, .stiffness = 450.0 / 7.0},
                               {.node_a = 1, .node_b = 3, .rest_length = std::nextafter(0.341, 1.0), .stiffness = 0.0},
                               {.node_a = 0, .node_b = 3, .rest_length = 1e-17, .stiffness = 1e17}};
  return Structure({"a", "b \"quoted\" \\ name", "ü-node", "d"}, x, rods, cables);
}

std::string JsonError(const std::string& text) {
  return testing::InvalidArgumentMessage([&] { ModelFromJson(text, "test.json"); });
}

void ExpectContains(const std::string& message, std::initializer_list<const char*> parts) {
  for (const char* part : parts) EXPECT_NE(message.find(part), std::string::npos) << "missing '" << part << "' in: " << message;
}

// ---- Round trips --------------------------------------------------------------------------------

TEST(ModelJson, RoundTripsTheSixStrutBallBitForBit) {
  const Structure s = SixStrutBall();
  ExpectIdentical(ModelFromJson(ModelToJson(s)), s);
}

TEST(ModelJson, RoundTripsAwkwardDoublesAndNamesBitForBit) {
  const Structure s = AwkwardStructure();
  const std::string text = ModelToJson(s);
  ExpectIdentical(ModelFromJson(text), s);
  // Writing the parsed model again gives the same text.
  EXPECT_EQ(ModelToJson(ModelFromJson(text)), text);
}

TEST(ModelJson, RoundTripsAnNtrtModelThroughAFile) {
  const Structure s = LoadNtrtYaml(std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/12BarCube.yaml", {.length_scale = 0.1});
  ScratchDirectory dir;
  SaveModelJson(dir.File("cube.json"), s);
  ExpectIdentical(LoadModelJson(dir.File("cube.json")), s);
}

TEST(ModelJson, WritesTheDocumentedSchema) {
  const nlohmann::json j = nlohmann::json::parse(ModelToJson(RegularPrism({.num_struts = 3})));
  EXPECT_EQ(j.at("format"), "tensegrity-model");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("node_names").size(), 6u);
  EXPECT_EQ(j.at("node_names")[0], "b0");
  EXPECT_EQ(j.at("nodes").size(), 6u);
  EXPECT_EQ(j.at("nodes")[0].size(), 3u);
  EXPECT_EQ(j.at("rods").size(), 3u);
  EXPECT_EQ(j.at("rods")[0], nlohmann::json({0, 4}));  // rod 0 joins b0 to t1
  for (const char* key : {"rod_lengths", "rod_masses", "rod_radii"}) EXPECT_EQ(j.at(key).size(), 3u) << key;
  EXPECT_EQ(j.at("cables").size(), 9u);
  EXPECT_EQ(j.at("rest_lengths").size(), 9u);
  EXPECT_EQ(j.at("stiffness").size(), 9u);
  EXPECT_EQ(j.size(), 11u);
}

TEST(ModelJson, AcceptsNodeNamesInsteadOfIndicesAndDefaultsOptionalKeys) {
  const Structure s = ModelFromJson(R"({
    "format": "tensegrity-model", "version": 1,
    "node_names": ["p", "q", "r", "s"],
    "nodes": [[0, 0, 0], [0, 0, 2], [1, 0, 0], [1, 0, 2]],
    "rods": [["p", "q"], [2, "s"]],
    "cables": [["p", "r"], ["q", "s"], [0, 3]],
    "rest_lengths": [0.5, 0.5, 1.5],
    "stiffness": [100, 100, 50.5]
  })");
  EXPECT_EQ(s.rod(0).node_a, 0);
  EXPECT_EQ(s.rod(0).node_b, 1);
  EXPECT_EQ(s.rod(1).node_a, 2);
  EXPECT_EQ(s.rod(1).node_b, 3);
  EXPECT_EQ(s.cable(1).node_a, 1);
  EXPECT_EQ(s.cable(1).node_b, 3);
  EXPECT_EQ(s.rod(0).length, 2.0);  // default: the start distance
  EXPECT_EQ(s.rod(0).mass, Rod{}.mass);
  EXPECT_EQ(s.rod(0).radius, Rod{}.radius);
  EXPECT_EQ(s.cable(2).stiffness, 50.5);
  // Without node_names the nodes are n0, n1, ... and those names work too.
  const Structure t = ModelFromJson(R"({"format": "tensegrity-model", "version": 1,
    "nodes": [[0, 0, 0], [0, 0, 2], [1, 0, 0], [1, 0, 2]], "rods": [["n0", "n1"], ["n2", "n3"]],
    "cables": [["n0", "n2"]], "rest_lengths": [0.5], "stiffness": [1]})");
  EXPECT_EQ(t.node_names()[3], "n3");
}

// ---- Bad models ---------------------------------------------------------------------------------

// A valid model with `key` replaced by `value` (or removed when value is empty).
std::string ModelWith(const std::string& key, const std::string& value) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "format": "tensegrity-model", "version": 1,
    "nodes": [[0, 0, 0], [0, 0, 2], [1, 0, 0], [1, 0, 2]],
    "rods": [[0, 1], [2, 3]],
    "cables": [[0, 2], [1, 3]],
    "rest_lengths": [0.5, 0.5],
    "stiffness": [100, 100]})");
  if (value.empty()) {
    j.erase(key);
  } else {
    j[key] = nlohmann::json::parse(value);
  }
  return j.dump();
}

TEST(ModelJsonErrors, MissingKeyIsNamed) {
  ExpectContains(JsonError(ModelWith("cables", "")), {"model file 'test.json'", "no key 'cables'"});
  ExpectContains(JsonError(ModelWith("format", "")), {"no key 'format'"});
}

TEST(ModelJsonErrors, WrongFormatOrVersionIsRefused) {
  ExpectContains(JsonError(ModelWith("format", R"("tensegrity")")), {"key 'format'", "\"tensegrity\"", "must be \"tensegrity-model\""});
  ExpectContains(JsonError(ModelWith("version", "2")), {"key 'version'", "2 (number)", "must be 1"});
}

TEST(ModelJsonErrors, WrongLengthsAreNamed) {
  const std::string path = BadFile("wrong_lengths.json");
  try {
    LoadModelJson(path);
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    ExpectContains(e.what(), {path.c_str(), "key 'rest_lengths'", "3 values for 2 cables", "one per cable"});
  }
  ExpectContains(JsonError(ModelWith("rod_masses", "[1]")), {"key 'rod_masses'", "1 values for 2 rods", "one per rod"});
  ExpectContains(JsonError(ModelWith("node_names", R"(["a", "b"])")), {"key 'node_names'", "2 names for 4 nodes"});
}

TEST(ModelJsonErrors, WrongTypesAreNamedWithIndexAndValue) {
  ExpectContains(JsonError(ModelWith("nodes", "[[0, 0, 0], [0, 0, 2], [1, \"x\", 0], [1, 0, 2]]")),
                 {"key 'nodes', index 2", "coordinate y = \"x\" (string)", "must be a number"});
  ExpectContains(JsonError(ModelWith("nodes", "[[0, 0, 0], [0, 0, 2], [1, 0], [1, 0, 2]]")),
                 {"key 'nodes', index 2", "[1,0] (array)", "must be [x, y, z]"});
  ExpectContains(JsonError(ModelWith("stiffness", "[100, null]")), {"key 'stiffness', index 1", "null", "must be a number (N/m)"});
  ExpectContains(JsonError(ModelWith("rods", "{\"a\": 1}")), {"key 'rods'", "(object)", "must be a list of [a, b] node pairs"});
  ExpectContains(JsonError(ModelWith("cables", "[[0, 2], [1]]")), {"key 'cables', index 1", "must be a pair [a, b]"});
  ExpectContains(JsonError(ModelWith("cables", "[[0, 2], [1, 3.0]]")), {"key 'cables', index 1", "3.0 (number)", "integer node index or a node name"});
  ExpectContains(JsonError(ModelWith("cables", "[[0, 2], [1, true]]")), {"key 'cables', index 1", "true (boolean)"});
}

TEST(ModelJsonErrors, BadNodeReferencesAreNamed) {
  ExpectContains(JsonError(ModelWith("cables", "[[0, 2], [1, 4]]")),
                 {"key 'cables', index 1", "node index 4 out of range", "[0, 3]"});
  ExpectContains(JsonError(ModelWith("cables", "[[0, 2], [1, -1]]")), {"node index -1 out of range"});
  ExpectContains(JsonError(ModelWith("rods", "[[0, 1], [2, \"n7\"]]")), {"key 'rods', index 1", "unknown node 'n7'"});
}

TEST(ModelJsonErrors, UnknownAndDuplicateKeysAreRefused) {
  ExpectContains(JsonError(ModelWith("rod_mass", "[1, 1]")), {"unknown key 'rod_mass'", "rod_masses"});
  const std::string duplicate = R"({"format": "tensegrity-model", "version": 1, "version": 1})";
  ExpectContains(JsonError(duplicate), {"key 'version' appears twice"});
}

TEST(ModelJsonErrors, SyntaxErrorGivesLineAndColumn) {
  const std::string path = BadFile("syntax_error.json");
  try {
    LoadModelJson(path);
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    ExpectContains(e.what(), {path.c_str(), "invalid JSON", "line 4, column"});
  }
  ExpectContains(JsonError(R"({"nodes": [[1e999, 0, 0]]})"), {"invalid JSON", "1e999"});
  ExpectContains(JsonError("[1, 2]"), {"the top level is [1,2] (array)", "must be an object"});
}

TEST(ModelJsonErrors, StructureRulesAreReportedWithTheSource) {
  ExpectContains(JsonError(ModelWith("rest_lengths", "[0.5, 0]")),
                 {"model file 'test.json'", "cable 1 (n1-n3)", "rest_length = 0 m", "must be finite and > 0"});
  ExpectContains(JsonError(ModelWith("rods", "[[0, 1], [1, 2]]")), {"model file 'test.json'", "on 2 rods"});
}

// ---- Forces -------------------------------------------------------------------------------------

TEST(ForcesJson, RoundTripsBitForBit) {
  Eigen::VectorXd f(5);
  f << 0.1 + 0.2, 45.0, 0.0, 1.0 / 3.0, std::nextafter(5.0, 6.0);
  const Eigen::VectorXd g = ForcesFromJson(ForcesToJson(f), 5);
  ASSERT_EQ(g.size(), 5);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(SameBits(f[i], g[i])) << i;
}

TEST(ForcesJson, AcceptsTheBestOfASearchResult) {
  const Eigen::VectorXd f = ForcesFromJson(R"({"strategy": "monte-carlo", "best": {"score": -0.01, "forces": [1, 2.5, 3]}})", 3);
  EXPECT_EQ(f, Eigen::Vector3d(1, 2.5, 3));
  // A top-level "forces" wins.
  EXPECT_EQ(ForcesFromJson(R"({"forces": [7], "best": {"forces": [8]}})", 1)[0], 7.0);
  // A negative expected size accepts any length.
  EXPECT_EQ(ForcesFromJson(R"({"forces": [1, 2]})", -1).size(), 2);
}

TEST(ForcesJson, WrongLengthSaysHowManyAndWhy) {
  const std::string path = BadFile("forces_23.json");
  try {
    LoadForcesJson(path, 24);
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("forces file '" + path + "': 23 values; the model has 24 cables in its cable order"),
              std::string::npos)
        << e.what();
  }
}

TEST(ForcesJson, NonNumericAndNonFiniteEntriesAreNamed) {
  const std::string path = BadFile("forces_not_numbers.json");
  try {
    LoadForcesJson(path, 4);
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    ExpectContains(e.what(), {path.c_str(), "key 'forces', index 2", "\"three\" (string)", "must be a number"});
  }
  try {
    ForcesFromJson(R"({"forces": [1, 1e400]})", 2, "f.json");
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    ExpectContains(e.what(), {"forces file 'f.json'", "invalid JSON"});
  }
  try {
    ForcesFromJson(R"({"force": [1, 2]})", 2, "f.json");
    FAIL() << "did not throw";
  } catch (const std::invalid_argument& e) {
    ExpectContains(e.what(), {"forces file 'f.json'", "no 'forces' list", "\"best\""});
  }
}

TEST(ForcesJson, MissingFileIsARuntimeErrorNamingThePath) {
  EXPECT_THROW(LoadForcesJson(BadFile("no_such_forces.json"), 24), std::runtime_error);
}

}  // namespace
}  // namespace tensegrity
