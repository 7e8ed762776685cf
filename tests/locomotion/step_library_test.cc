#include "locomotion/step_library.h"

#include <set>

#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity::locomotion {
namespace {

struct Fixture {
  Structure ball = SixStrutBall();
  std::shared_ptr<const EquilibriumSolver> solver = MakeEquilibriumSolver("newton");
  FaceGraph graph = BuildFaceGraph(ball, ZeroActuationShape(ball, *solver));
  SymmetryGroup group = ComputeSymmetryGroup(ball, graph);
  std::vector<TransitionClass> classes = TransitionClasses(graph, group);
  StepLibrary library = [this] {
    StepLibraryOptions options;
    options.strategies = {"evolution"};
    options.config.evolution.generations = 2;
    options.config.evolution.samples = 10;
    options.max_evaluations = 20;
    return BuildStepLibrary(ball, solver, "newton", "six-strut", graph, classes, options);
  }();
};
const Fixture& F() {
  static const Fixture f;
  return f;
}

TEST(StepLibrary, HasOneVerifiedStepPerTransitionClass) {
  const Fixture& f = F();
  ASSERT_EQ(f.library.steps.size(), f.classes.size());
  for (const StepEntry& s : f.library.steps) {
    ASSERT_TRUE(s.found) << "class " << s.transition_class;
    ASSERT_EQ(s.forces.size(), 24);
    EXPECT_EQ(s.strategy, "evolution");
    // Re-solve independently and recompute the score.
    const EquilibriumResult eq = f.solver->Solve(f.ball, s.forces);
    ASSERT_TRUE(eq.converged());
    EXPECT_NEAR(HullSignedEdgeDistance(f.graph, s.face, s.edge, eq.positions,
                                       CenterOfMass(f.ball, eq.positions)),
                s.score, 1e-9);
    EXPECT_LE(s.score, s.attempts.front().score);
    for (int c = 0; c < 24; ++c) {
      EXPECT_GE(s.forces(c), 0.0);
      EXPECT_LE(s.forces(c), 45.0);
    }
  }
}

// The step of every class member, mapped by the symmetry, has the class's score on that member.
TEST(StepLibrary, MappedStepsScoreTheSameOnEveryMember) {
  const Fixture& f = F();
  for (std::size_t k = 0; k < f.classes.size(); ++k) {
    for (const auto& m : f.classes[k].members) {
      const Eigen::VectorXd forces = StepForces(f.library, f.group, f.classes, m[0], m[1]);
      const EquilibriumResult eq = f.solver->Solve(f.ball, forces);
      ASSERT_TRUE(eq.converged());
      EXPECT_NEAR(HullSignedEdgeDistance(f.graph, m[0], m[1], eq.positions,
                                         CenterOfMass(f.ball, eq.positions)),
                  f.library.steps[k].score, 1e-6);
    }
  }
}

TEST(StepLibrary, JsonRoundTripKeepsForcesAndProvenance) {
  const Fixture& f = F();
  const StepLibrary back =
      StepLibraryFromJson(nlohmann::json::parse(ToJson(f.library).dump()), 24,
                          static_cast<int>(f.classes.size()));
  ASSERT_EQ(back.steps.size(), f.library.steps.size());
  for (std::size_t k = 0; k < back.steps.size(); ++k) {
    EXPECT_EQ(back.steps[k].forces, f.library.steps[k].forces);
    EXPECT_EQ(back.steps[k].strategy, f.library.steps[k].strategy);
    EXPECT_EQ(back.steps[k].score, f.library.steps[k].score);
  }
  EXPECT_THROW(StepLibraryFromJson(ToJson(f.library), 24, 5), std::invalid_argument);
}

TEST(StepLibrary, RefusesInvalidOptions) {
  const Fixture& f = F();
  StepLibraryOptions options;
  options.max_evaluations = 0;
  EXPECT_THROW(BuildStepLibrary(f.ball, f.solver, "newton", "six-strut", f.graph, f.classes, options),
               std::invalid_argument);
  options = {};
  options.strategies = {"no-such-strategy"};
  EXPECT_THROW(BuildStepLibrary(f.ball, f.solver, "newton", "six-strut", f.graph, f.classes, options),
               std::invalid_argument);
}

// Every winner carries the executable-step checks, re-run here independently on the class's
// search structure; where it tips, the landing predicted from its tipping-point shape is a hull
// face across the tipping edge.
TEST(StepLibrary, EveryStepCarriesItsStepChecksAndLandingPrediction) {
  const Fixture& f = F();
  for (const StepEntry& s : f.library.steps) {
    ASSERT_TRUE(s.check.has_value()) << "class " << s.transition_class;
    EXPECT_EQ(s.check->passed, s.check->failures.empty());
    EXPECT_TRUE(s.check->reachability_checked);
    if (!s.check->landing) {
      EXPECT_TRUE(std::isnan(s.check->tipping_fraction));
      continue;
    }
    const auto& face = f.graph.faces[s.face].nodes;
    const auto& edge = s.check->landing->tipping_edge;
    EXPECT_EQ(std::set<int>(edge.begin(), edge.end()),
              std::set<int>({face[s.edge], face[(s.edge + 1) % 3]}));
    const int landed = f.graph.FindFace(s.check->landing->landing_nodes);
    EXPECT_EQ(s.landing_as_graph, landed == s.landing_face);
    EXPECT_TRUE(std::isfinite(s.landing_com_margin) || landed < 0);
  }
  const nlohmann::json doc = ToJson(f.library);
  for (const auto& e : doc["steps"]) EXPECT_TRUE(e["provenance"]["checks"].is_object());
}

}  // namespace
}  // namespace tensegrity::locomotion
