#include "formfind/ntrt_yaml.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/LU>
#include <gtest/gtest.h>

#include "common/invalid_argument.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

std::string NtrtFile(const std::string& name) { return std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + name; }
std::string BadFile(const std::string& name) { return std::string(TENSEGRITY_TEST_DATA_DIR) + "/bad/" + name; }

using testing::InvalidArgumentMessage;

std::string YamlError(const std::string& text, const NtrtLoadOptions& options = {}) {
  return InvalidArgumentMessage([&] { LoadNtrtYamlString(text, options, "test.yaml"); });
}

// A valid two-rod file; tests replace pieces of it.
const char* kNodes = R"(
nodes:
  n0: [0, 0, 0]
  n1: [0, 10, 0]
  n2: [5, 0, 0]
  n3: [5, 10, 0]
)";
const char* kPairs = R"(
pair_groups:
  rod:
    - [n0, n1]
    - [n2, n3]
  string:
    - [n0, n2]
    - [n1, n3]
)";
const char* kBuilders = R"(
builders:
  rod:
    class: tgRodInfo
    parameters: {density: 2.0, radius: 0.1}
  string:
    class: tgBasicActuatorInfo
    parameters: {stiffness: 100, pretension: 10}
)";
std::string Valid() { return std::string(kNodes) + kPairs + kBuilders; }

// ---- The five NTRT files ------------------------------------------------------------------------

TEST(NtrtYaml, LoadsSixBarSphereAsSixStrutBallInMetres) {
  const Structure s = LoadNtrtYaml(NtrtFile("6BarSphere.yaml"), {.length_scale = 0.1});
  EXPECT_EQ(s.num_nodes(), 12);
  EXPECT_EQ(s.num_rods(), 6);
  EXPECT_EQ(s.num_cables(), 24);
  EXPECT_EQ(s.closed_faces().size(), 8u);
  EXPECT_EQ(s.node_names().front(), "n0");
  EXPECT_EQ(s.node_names().back(), "n11");
  for (const Rod& rod : s.rods()) {
    EXPECT_NEAR(rod.length, 1.0, 1e-12);                                // 10 dm
    EXPECT_NEAR(rod.radius, 0.019, 1e-15);                              // "0.019 m scaled by 10"
    EXPECT_NEAR(rod.mass, 0.577 * M_PI * 0.19 * 0.19 * 10.0, 1e-12);  // kg, no rescaling
  }
  // Rest length = start length − pretension / stiffness, with the pretension 100 "N scaled by
  // 10" = 10 N and the stiffness 400 N/m unchanged.
  const Eigen::VectorXd start = CableLengths(s, s.initial_positions());
  for (int c = 0; c < s.num_cables(); ++c) {
    EXPECT_NEAR(s.cable(c).rest_length, start[c] - 10.0 / 400.0, 1e-12) << s.CableLabel(c);
    EXPECT_EQ(s.cable(c).stiffness, 400.0);
  }
}

TEST(NtrtYaml, LoadsSuperBallWithSixRodsTwentyFourCablesAndEightClosedFaces) {
  const Structure s = LoadNtrtYaml(NtrtFile("SuperBall.yaml"), {.length_scale = 0.1});
  EXPECT_EQ(s.num_rods(), 6);
  EXPECT_EQ(s.num_cables(), 24);
  EXPECT_EQ(s.closed_faces().size(), 8u);
  for (const Rod& rod : s.rods()) EXPECT_NEAR(rod.length, 1.684, 1e-12);
  const Eigen::VectorXd start = CableLengths(s, s.initial_positions());
  for (int c = 0; c < s.num_cables(); ++c) {
    EXPECT_NEAR(s.cable(c).rest_length, start[c] - 245.2 / 613.0, 1e-12) << s.CableLabel(c);
  }
  // Every closed face joins three different rods, and every node has four cables.
  for (const Face& f : s.closed_faces()) {
    EXPECT_NE(s.RodOfNode(f.nodes[0]), s.RodOfNode(f.nodes[1]));
    EXPECT_NE(s.RodOfNode(f.nodes[1]), s.RodOfNode(f.nodes[2]));
    EXPECT_NE(s.RodOfNode(f.nodes[0]), s.RodOfNode(f.nodes[2]));
  }
  for (int i = 0; i < s.num_nodes(); ++i) {
    int degree = 0;
    for (const Cable& c : s.cables()) degree += (c.node_a == i) + (c.node_b == i);
    EXPECT_EQ(degree, 4) << s.node_names()[i];
  }
}

TEST(NtrtYaml, LoadsTwelveBarCube) {
  // Counts checked independently from the file: 24 nodes, 12 rods, 36 cables, 8 cable triangles.
  const Structure s = LoadNtrtYaml(NtrtFile("12BarCube.yaml"));
  EXPECT_EQ(s.num_nodes(), 24);
  EXPECT_EQ(s.num_rods(), 12);
  EXPECT_EQ(s.num_cables(), 36);
  EXPECT_EQ(s.closed_faces().size(), 8u);
  const Eigen::VectorXd start = CableLengths(s, s.initial_positions());
  for (int c = 0; c < s.num_cables(); ++c) {
    EXPECT_NEAR(s.cable(c).rest_length, start[c] - 400.0 / 800.0, 1e-12);
  }
}

TEST(NtrtYaml, LoadsThreePrismWithTwoCableGroupsOfDifferentPretension) {
  const Structure s = LoadNtrtYaml(NtrtFile("3Prism.yaml"));
  EXPECT_EQ(s.num_rods(), 3);
  EXPECT_EQ(s.num_cables(), 9);
  EXPECT_EQ(s.closed_faces().size(), 2u);
  // Cables in file order: six horizontal (about 10 long, 3000 / 1000 = 3 shorter at rest), then
  // three vertical (5 long, 1000 / 1000 = 1 shorter).
  const Eigen::VectorXd start = CableLengths(s, s.initial_positions());
  EXPECT_DOUBLE_EQ(start[0], 10.0);
  for (int c = 0; c < 6; ++c) EXPECT_NEAR(s.cable(c).rest_length, start[c] - 3.0, 1e-12) << s.CableLabel(c);
  for (int c = 6; c < 9; ++c) EXPECT_NEAR(s.cable(c).rest_length, 5.0 - 1.0, 1e-12) << s.CableLabel(c);
  EXPECT_EQ(s.CableLabel(6), "cable 6 (bottom1-top1)");
  // Rod mass = density × π r² × length.
  const double length = (s.initial_positions().col(s.rod(0).node_b) - s.initial_positions().col(s.rod(0).node_a)).norm();
  EXPECT_NEAR(s.rod(0).mass, 0.688 * M_PI * 0.31 * 0.31 * length, 1e-12);
}

TEST(NtrtYaml, RefusesTetrahedronAsNotATensegrityOfIsolatedRods) {
  const std::string path = NtrtFile("Tetrahedron.yaml");
  const std::string message = InvalidArgumentMessage([&] { LoadNtrtYaml(path); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("node 'center'"), std::string::npos) << message;
  EXPECT_NE(message.find("4 rods"), std::string::npos) << message;
  EXPECT_NE(message.find("not a tensegrity of isolated rods"), std::string::npos) << message;
}

// ---- Frames, scale and options ------------------------------------------------------------------

TEST(NtrtYaml, RotatesNtrtYUpIntoZUpByAProperRotation) {
  const Structure z_up = LoadNtrtYaml(NtrtFile("6BarSphere.yaml"));
  const Structure y_up = LoadNtrtYaml(NtrtFile("6BarSphere.yaml"), {.y_up_to_z_up = false});
  // n1 = [0, 10, 0] in the file: 10 up.
  EXPECT_EQ(y_up.initial_positions().col(1), Eigen::Vector3d(0, 10, 0));
  EXPECT_EQ(z_up.initial_positions().col(1), Eigen::Vector3d(0, 0, 10));
  // n4 = [3.09, 1.91, 5.0] -> (x, −z, y).
  EXPECT_EQ(z_up.initial_positions().col(4), Eigen::Vector3d(3.09, -5.0, 1.91));
  // A rotation keeps every distance and the handedness (det = +1).
  const Positions& a = y_up.initial_positions();
  const Positions& b = z_up.initial_positions();
  const Eigen::Matrix3d before = (Eigen::Matrix3d() << a.col(1) - a.col(0), a.col(3) - a.col(0), a.col(4) - a.col(0)).finished();
  const Eigen::Matrix3d after = (Eigen::Matrix3d() << b.col(1) - b.col(0), b.col(3) - b.col(0), b.col(4) - b.col(0)).finished();
  EXPECT_NEAR(before.determinant(), after.determinant(), 1e-9);
  EXPECT_NE(before.determinant(), 0.0);
}

TEST(NtrtYaml, LengthScaleScalesLengthsAndForcesButNotStiffnessOrMass) {
  const Structure unit = LoadNtrtYamlString(Valid(), {}, "test.yaml");
  const Structure dm = LoadNtrtYamlString(Valid(), {.length_scale = 0.1}, "test.yaml");
  EXPECT_DOUBLE_EQ(unit.rod(0).length, 10.0);
  EXPECT_DOUBLE_EQ(dm.rod(0).length, 1.0);
  EXPECT_DOUBLE_EQ(unit.rod(0).radius, 0.1);
  EXPECT_DOUBLE_EQ(dm.rod(0).radius, 0.01);
  EXPECT_DOUBLE_EQ(unit.rod(0).mass, dm.rod(0).mass);
  EXPECT_DOUBLE_EQ(dm.rod(0).mass, 2.0 * M_PI * 0.01 * 10.0);
  EXPECT_EQ(unit.cable(0).stiffness, dm.cable(0).stiffness);
  EXPECT_DOUBLE_EQ(unit.cable(0).rest_length, 5.0 - 10.0 / 100.0);
  EXPECT_NEAR(dm.cable(0).rest_length, 0.1 * (5.0 - 10.0 / 100.0), 1e-15);
}

TEST(NtrtYaml, OverridesReplaceTheFilesValues) {
  const Structure s = LoadNtrtYamlString(
      Valid(), {.stiffness = 450.0, .pretension = 0.0, .rod_mass = 1.5, .rod_radius = 0.00635}, "test.yaml");
  EXPECT_EQ(s.cable(0).stiffness, 450.0);
  EXPECT_DOUBLE_EQ(s.cable(0).rest_length, 5.0);  // no pretension: the start length
  EXPECT_EQ(s.rod(1).mass, 1.5);
  EXPECT_EQ(s.rod(1).radius, 0.00635);
  const Structure r = LoadNtrtYamlString(Valid(), {.rest_length = 0.341}, "test.yaml");
  EXPECT_EQ(r.cable(1).rest_length, 0.341);
}

TEST(NtrtYaml, RefusesInvalidOptions) {
  EXPECT_NE(YamlError(Valid(), {.length_scale = 0}).find("length_scale = 0"), std::string::npos);
  EXPECT_NE(YamlError(Valid(), {.stiffness = -1.0}).find("stiffness = -1 N/m; must be finite and >= 0"),
            std::string::npos);
  EXPECT_NE(YamlError(Valid(), {.rest_length = 0.0}).find("rest_length = 0 m; must be finite and > 0"),
            std::string::npos);
  NtrtLoadOptions bad{.rod_mass = -2.0};
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("rod_mass = -2 kg"), std::string::npos) << why;
  EXPECT_TRUE(NtrtLoadOptions{}.IsValid(&why));
}

TEST(NtrtYaml, BuilderMatchesPairGroupsCarryingAllItsTags) {
  std::string text = std::string(kNodes) + R"(
pair_groups:
  rod left:
    - [n0, n1]
  right rod:
    - [n2, n3]
  string extra:
    - [n0, n2]
    - [n1, n3]
)" + kBuilders;
  const Structure s = LoadNtrtYamlString(text, {}, "test.yaml");
  EXPECT_EQ(s.num_rods(), 2);
  EXPECT_EQ(s.num_cables(), 2);
}

TEST(NtrtYaml, MissingParametersTakeNtrtDefaults) {
  std::string text = std::string(kNodes) + kPairs + R"(
builders:
  rod:
    class: tgRodInfo
  string:
    class: tgBasicActuatorInfo
    parameters: {damping: 3, max_tension: 2000, moveCablePointAToEdge: false}
)";
  const Structure s = LoadNtrtYamlString(text, {}, "test.yaml");
  EXPECT_DOUBLE_EQ(s.rod(0).radius, 0.5);
  EXPECT_DOUBLE_EQ(s.rod(0).mass, 1.0 * M_PI * 0.25 * 10.0);
  EXPECT_EQ(s.cable(0).stiffness, 1000.0);
  EXPECT_DOUBLE_EQ(s.cable(0).rest_length, 5.0);  // pretension 0
}

// ---- Bad input: every message names the file, the item, the value and the rule ------------------

void ExpectContains(const std::string& message, std::initializer_list<const char*> parts) {
  for (const char* part : parts) EXPECT_NE(message.find(part), std::string::npos) << "missing '" << part << "' in: " << message;
}

TEST(NtrtYamlErrors, SyntaxErrorGivesLineAndColumn) {
  const std::string path = BadFile("syntax_error.yaml");
  const std::string message = InvalidArgumentMessage([&] { LoadNtrtYaml(path); });
  ExpectContains(message, {path.c_str(), "YAML syntax error at line", "column"});
}

TEST(NtrtYamlErrors, UnknownNodeInPairGroupIsNamed) {
  const std::string path = BadFile("unknown_node.yaml");
  const std::string message = InvalidArgumentMessage([&] { LoadNtrtYaml(path); });
  ExpectContains(message, {path.c_str(), "line 13", "pair group 'string'", "unknown node 'n9'", "defined under 'nodes'"});
}

TEST(NtrtYamlErrors, NegativeRestLengthNamesCableValuesAndRule) {
  const std::string path = BadFile("negative_rest_length.yaml");
  const std::string message = InvalidArgumentMessage([&] { LoadNtrtYaml(path); });
  ExpectContains(message, {path.c_str(), "cable 0 (n0-n2", "start length − pretension / stiffness",
                           "5 m − 1000 N / 100 N/m = -5 m", "must be > 0"});
}

TEST(NtrtYamlErrors, SubstructuresAreRefusedNotIgnored) {
  const std::string path = BadFile("substructures.yaml");
  const std::string message = InvalidArgumentMessage([&] { LoadNtrtYaml(path); });
  ExpectContains(message, {path.c_str(), "'substructures'", "not supported"});
  ExpectContains(YamlError(Valid() + "bond_groups:\n  string: {}\n"), {"'bond_groups'", "not supported"});
}

TEST(NtrtYamlErrors, UnreadableFileIsARuntimeErrorNamingThePath) {
  const std::string path = BadFile("does_not_exist.yaml");
  try {
    LoadNtrtYaml(path);
    FAIL() << "did not throw";
  } catch (const std::runtime_error& e) {
    ExpectContains(e.what(), {path.c_str(), "No such file"});
  }
}

TEST(NtrtYamlErrors, BadCoordinatesAreNamed) {
  auto with_n1 = [&](const std::string& value) {
    return "nodes:\n  n0: [0, 0, 0]\n  n1: " + value + "\n  n2: [5, 0, 0]\n  n3: [5, 10, 0]\n" + kPairs + kBuilders;
  };
  ExpectContains(YamlError(with_n1("[0, ten, 0]")),
                 {"test.yaml", "line 3", "node 'n1'", "coordinate y = 'ten' is not a number"});
  ExpectContains(YamlError(with_n1("[0, .inf, 0]")), {"node 'n1'", "coordinate y = .inf", "finite"});
  ExpectContains(YamlError(with_n1("[0, 10]")), {"node 'n1'", "a list of 2 items", "three coordinates"});
  ExpectContains(YamlError(with_n1("{x: 1}")), {"node 'n1'", "a map", "three coordinates"});
  ExpectContains(YamlError(with_n1("[0, [1], 0]")), {"node 'n1'", "coordinate y", "not a number"});
}

TEST(NtrtYamlErrors, DuplicateNodeNameIsRefused) {
  const std::string text = "nodes:\n  n0: [0, 0, 0]\n  n0: [1, 0, 0]\n" + std::string(kPairs) + kBuilders;
  ExpectContains(YamlError(text), {"line 3", "node 'n0' is defined twice"});
}

TEST(NtrtYamlErrors, NegativeParametersAreRefused) {
  auto with = [&](const std::string& rod, const std::string& cable) {
    return std::string(kNodes) + kPairs + "builders:\n  rod:\n    class: tgRodInfo\n    parameters: {" + rod +
           "}\n  string:\n    class: tgBasicActuatorInfo\n    parameters: {" + cable + "}\n";
  };
  ExpectContains(YamlError(with("density: 1, radius: 0.1", "stiffness: -100, pretension: 10")),
                 {"builder 'string'", "stiffness = -100 (N/m); must be >= 0"});
  ExpectContains(YamlError(with("density: 1, radius: 0.1", "stiffness: 100, pretension: -1")),
                 {"builder 'string'", "pretension = -1", "must be >= 0"});
  ExpectContains(YamlError(with("density: 1, radius: -0.1", "stiffness: 100")),
                 {"builder 'rod'", "radius = -0.1", "must be >= 0"});
  ExpectContains(YamlError(with("density: -1, radius: 0.1", "stiffness: 100")),
                 {"builder 'rod'", "density = -1", "must be >= 0"});
  ExpectContains(YamlError(with("density: 0, radius: 0.1", "stiffness: 100")),
                 {"rod 0 (n0-n1", "mass = density × π radius² × length", "must be > 0"});
  ExpectContains(YamlError(with("density: one, radius: 0.1", "stiffness: 100")),
                 {"builder 'rod'", "parameter density = 'one'", "finite number"});
  ExpectContains(YamlError(with("density: 1, radius: 0.1", "stiffness: 0, pretension: 5")),
                 {"cable 0 (n0-n2", "stiffness 0", "cannot hold a pretension"});
}

TEST(NtrtYamlErrors, UnknownClassOrParameterIsRefused) {
  std::string box = std::string(kNodes) + kPairs + "builders:\n  rod:\n    class: tgBoxInfo\n  string:\n    class: tgBasicActuatorInfo\n";
  ExpectContains(YamlError(box), {"builder 'rod'", "class 'tgBoxInfo' is not supported"});
  std::string typo = std::string(kNodes) + kPairs + "builders:\n  rod:\n    class: tgRodInfo\n    parameters: {densty: 1}\n  string:\n    class: tgBasicActuatorInfo\n";
  ExpectContains(YamlError(typo), {"builder 'rod'", "parameter 'densty' is not a tgRodInfo parameter", "density"});
  std::string no_class = std::string(kNodes) + kPairs + "builders:\n  rod:\n    parameters: {density: 1}\n  string:\n    class: tgBasicActuatorInfo\n";
  ExpectContains(YamlError(no_class), {"builder 'rod'", "no 'class'"});
}

TEST(NtrtYamlErrors, PairGroupMatchingNoBuilderNamesTheTag) {
  std::string text = std::string(kNodes) + kPairs + "  cable:\n    - [n0, n3]\n" + kBuilders;
  ExpectContains(YamlError(text), {"pair group 'cable'", "match no builder", "'rod', 'string'"});
  // NTRT's default builders for "rod" and "string" are not assumed.
  std::string no_string_builder = std::string(kNodes) + kPairs + "builders:\n  rod:\n    class: tgRodInfo\n";
  ExpectContains(YamlError(no_string_builder), {"pair group 'string'", "match no builder", "default builder"});
}

TEST(NtrtYamlErrors, PairGroupMatchingSeveralBuildersIsRefused) {
  std::string text = std::string(kNodes) + R"(
pair_groups:
  rod:
    - [n0, n1]
    - [n2, n3]
  string rod:
    - [n0, n2]
)" + kBuilders;
  ExpectContains(YamlError(text), {"pair group 'string rod'", "several builders", "'rod', 'string'", "exactly one"});
}

TEST(NtrtYamlErrors, DuplicatePairsAndSelfPairsAreRefused) {
  std::string twice = std::string(kNodes) + kPairs + "    - [n2, n0]\n" + kBuilders;
  ExpectContains(YamlError(twice), {"pair group 'string', pair 2 [n2, n0]", "already joined", "pair group 'string'", "joined once"});
  std::string across = std::string(kNodes) + kPairs + "    - [n1, n0]\n" + kBuilders;
  ExpectContains(YamlError(across), {"[n1, n0]", "already joined by a pair in pair group 'rod'"});
  std::string self = std::string(kNodes) + kPairs + "    - [n3, n3]\n" + kBuilders;
  ExpectContains(YamlError(self), {"[n3, n3]", "joins a node to itself"});
  std::string arity = std::string(kNodes) + kPairs + "    - [n0, n1, n2]\n" + kBuilders;
  ExpectContains(YamlError(arity), {"pair group 'string', pair 2", "a list of 3 items", "two node names"});
}

TEST(NtrtYamlErrors, NodeOnNoRodIsRefused) {
  std::string text = std::string(kNodes) + "  n4: [9, 9, 9]\n" + kPairs + kBuilders;
  ExpectContains(YamlError(text), {"test.yaml", "node 'n4' lies on no rod", "isolated rods"});
}

TEST(NtrtYamlErrors, UnknownOrMissingTopLevelKeysAreRefused) {
  ExpectContains(YamlError(Valid() + "pairgroups: {}\n"), {"unknown top-level key 'pairgroups'", "nodes, pair_groups and builders"});
  ExpectContains(YamlError(std::string(kNodes) + kPairs), {"no 'builders' key"});
  ExpectContains(YamlError(""), {"the file is empty"});
  ExpectContains(YamlError("- 1\n- 2\n"), {"the top level is a list of 2 items", "must be a map"});
}

}  // namespace
}  // namespace tensegrity
