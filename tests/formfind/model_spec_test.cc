#include "formfind/model_spec.h"

#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "formfind/atomic_file.h"
#include "formfind/model_json.h"

namespace tensegrity {
namespace {

namespace fs = std::filesystem;

std::string NtrtFile(const std::string& name) { return std::string(TENSEGRITY_SHARED_MODELS_DIR) + "/" + name; }

std::string SpecError(const std::string& spec) {
  try {
    LoadModel(spec);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "LoadModel(\"" << spec << "\") did not throw std::invalid_argument";
  return "";
}

TEST(ModelSpec, SixStrutIsThePapersBall) {
  const Structure s = LoadModel("six-strut");
  const Structure expected = SixStrutBall();
  EXPECT_EQ(s.num_rods(), 6);
  EXPECT_EQ(s.num_cables(), 24);
  EXPECT_EQ(s.initial_positions(), expected.initial_positions());
  const Structure heavier = LoadModel("six-strut", {.six_strut = {.rod_mass = 2.5}});
  EXPECT_EQ(heavier.rod(0).mass, 2.5);
}

TEST(ModelSpec, PrismTakesItsStrutCountFromTheSpec) {
  const Structure s = LoadModel("prism:5", {.prism = {.num_struts = 3, .stiffness = 77.0}});
  EXPECT_EQ(s.num_rods(), 5);
  EXPECT_EQ(s.num_cables(), 15);
  EXPECT_EQ(s.cable(0).stiffness, 77.0);
  EXPECT_EQ(LoadModel("prism:3").closed_faces().size(), 2u);
}

TEST(ModelSpec, RefusesPrismsWithTooFewOrNonIntegerStruts) {
  for (const char* spec : {"prism:2", "prism:0", "prism:-4"}) {
    const std::string m = SpecError(spec);
    EXPECT_NE(m.find(spec), std::string::npos) << m;
    EXPECT_NE(m.find("N >= 3"), std::string::npos) << m;
  }
  for (const char* spec : {"prism:3.5", "prism:x", "prism:", "prism: 4", "prism:4 ", "prism:+4"}) {
    const std::string m = SpecError(spec);
    EXPECT_NE(m.find("not an integer"), std::string::npos) << spec << ": " << m;
  }
  EXPECT_NE(SpecError("prism:99999999999999999999").find("too large"), std::string::npos);
}

TEST(ModelSpec, LoadsNtrtYamlWithTheNtrtOptions) {
  const Structure s = LoadModel(NtrtFile("SuperBall.yaml"), {.ntrt = {.length_scale = 0.1}});
  EXPECT_EQ(s.num_rods(), 6);
  EXPECT_NEAR(s.rod(0).length, 1.684, 1e-12);
}

TEST(ModelSpec, LoadsNativeJsonAndMatchesExtensionsCaseInsensitively) {
  const fs::path dir = fs::temp_directory_path() / ("tensegrity_model_spec_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const Structure prism = RegularPrism({.num_struts = 4});
  SaveModelJson((dir / "prism.JSON").string(), prism);
  const Structure loaded = LoadModel((dir / "prism.JSON").string());
  EXPECT_EQ(loaded.num_rods(), 4);
  EXPECT_EQ(loaded.initial_positions(), prism.initial_positions());
  WriteFileAtomically((dir / "prism.YML").string(), ReadFile(NtrtFile("3Prism.yaml")));
  EXPECT_EQ(LoadModel((dir / "prism.YML").string()).num_cables(), 9);
  fs::remove_all(dir);
}

TEST(ModelSpec, UnknownSpecListsTheAcceptedForms) {
  for (const char* spec : {"six_strut", "icosahedron", "model.txt", ""}) {
    const std::string m = SpecError(spec);
    for (const char* form : {"six-strut", "prism:N", "PATH.yaml", "PATH.yml", "PATH.json"}) {
      EXPECT_NE(m.find(form), std::string::npos) << spec << ": " << m;
    }
  }
}

TEST(ModelSpec, RefusalOfAFileNamesTheFile) {
  const std::string path = NtrtFile("Tetrahedron.yaml");
  const std::string m = SpecError(path);
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("isolated rods"), std::string::npos) << m;
  EXPECT_THROW(LoadModel("/nonexistent/model.json"), std::runtime_error);
}

}  // namespace
}  // namespace tensegrity
