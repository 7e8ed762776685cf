// Extreme inputs for every registered equilibrium solver (EquilibriumSolverNames(), DR once per
// mass scheme): all forces zero, all at f_max, one cable at f_max and the rest zero, forces that
// leave cables slack, start geometries with two nodes almost coincident, cable stiffness ×1e-6
// and ×1e6, an iteration cap too small to converge, and wall-clock limits. Whatever the input, a
// solve returns (every case runs under SolveOptions::time_limit_s, so a solver that loops ends
// with kTimeLimit, which these tests then report) with a termination; a converged result is
// below the solver's tolerance with every field finite, and a failure says why; no result holds
// a NaN coordinate; a collapse onto pulling cables of zero length is never called converged; a
// start whose rods have no direction is refused, naming the rod. Where the answer is known it is
// checked: uniform actuation of the six-strut ball has the expanded octahedron as its
// equilibrium, every cable sqrt(6)/4 × R0 long whatever the stiffness, and elsewhere a converged
// answer must match Newton's. Last, a sweep of random force vectors through every solver must
// converge every time (bench/solver_sweep_benchmark.cc runs 10,000).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "formfind/closed_forms.h"
#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/statics.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"

namespace tensegrity {
namespace {

constexpr double kForceMax = 45.0;  // f_max, N (Table 1)
// Every case's wall-clock limit: far above any case's solve time (milliseconds; ~0.2 s for DR's
// 100,000-iteration cap), so that reaching it means the solver looped.
constexpr double kCaseTimeLimit = 20.0;

// A solver under test: a registry name and, for "dr", its mass scheme. Besides the paper's
// uniform masses, DR runs with Barnes' stiffness masses and with the adaptive time step, each
// with back-step as they are tuned (dynamic_relaxation.h, MassScheme).
struct SolverSpec {
  std::string label;  // in the test name
  std::string name;   // registry name
  MassScheme mass_scheme = MassScheme::kUniform;

  // `options` with this spec's DR mass scheme.
  EquilibriumSolverOptions Configure(EquilibriumSolverOptions options = {}) const {
    if (name == "dr" && mass_scheme != MassScheme::kUniform) {
      options.dr.mass_scheme = mass_scheme;
      options.dr.back_step = true;
    }
    return options;
  }
  std::unique_ptr<EquilibriumSolver> Make(const EquilibriumSolverOptions& options = {}) const {
    return MakeEquilibriumSolver(name, Configure(options));
  }
};

void PrintTo(const SolverSpec& spec, std::ostream* os) { *os << spec.label; }

// Every registered solver, DR once per mass scheme.
std::vector<SolverSpec> Solvers() {
  std::vector<SolverSpec> specs;
  for (const std::string& name : EquilibriumSolverNames()) {
    specs.push_back({name, name});
    if (name == "dr") {
      specs.push_back({"dr_stiffness_masses", "dr", MassScheme::kStiffness});
      specs.push_back({"dr_adaptive_time_step", "dr", MassScheme::kAdaptiveTimeStep});
    }
  }
  return specs;
}

// The convergence tolerance of solver `name` with `options`, N.
double Tolerance(const std::string& name, const EquilibriumSolverOptions& options) {
  if (name == "dr") return options.dr.residual_tolerance;
  if (name == "newton") return options.newton.residual_tolerance;
  return options.ceres.residual_tolerance;
}

// `structure` with every cable's stiffness multiplied by `factor` (Structure is immutable: rebuilt
// from its parts through the validating constructor).
Structure ScaleStiffness(const Structure& structure, double factor) {
  std::vector<Cable> cables = structure.cables();
  for (Cable& cable : cables) cable.stiffness *= factor;
  return Structure(structure.node_names(), structure.initial_positions(), structure.rods(),
                   cables);
}

// The structure's start with node `moved` put `distance` m from node `anchor` along +x.
Positions StartWithNodesApart(const Structure& structure, int anchor, int moved, double distance) {
  Positions start = structure.initial_positions();
  start.col(moved) = start.col(anchor) + Eigen::Vector3d(distance, 0, 0);
  return start;
}

// A cable whose two ends lie on different rods (every cable of an isolated-rod tensegrity).
const Cable& FirstCable(const Structure& structure) { return structure.cable(0); }

// What every solve must give, whatever the input.
void ExpectWellFormed(const Structure& structure, const EquilibriumResult& r, double tolerance) {
  EXPECT_STRNE(ToString(r.termination), "unknown");
  ASSERT_EQ(r.positions.cols(), structure.num_nodes());
  EXPECT_TRUE(r.positions.allFinite()) << "a non-finite coordinate in the result";
  EXPECT_FALSE(std::isnan(r.residual));
  EXPECT_TRUE(std::isfinite(r.wall_time_s));
  ASSERT_EQ(r.cable_lengths.size(), structure.num_cables());
  EXPECT_TRUE(r.cable_lengths.allFinite());
  EXPECT_FALSE(r.cable_tensions.hasNaN());
  EXPECT_FALSE(r.rod_compressions.hasNaN());
  EXPECT_NE(r.termination, EquilibriumTermination::kTimeLimit)
      << "reached the " << kCaseTimeLimit << " s limit: the solver looped";
  if (r.converged()) {
    EXPECT_LE(r.residual, tolerance);
    EXPECT_TRUE(r.cable_tensions.allFinite());
    EXPECT_TRUE(r.rod_compressions.allFinite());
    EXPECT_LE(r.max_rod_length_error, 1e-9);  // exact rods: projection (DR) or manifold
  } else {
    EXPECT_FALSE(r.message.empty()) << "a failure must say why";
  }
}

enum class Expect {
  kConverged,      // every solver converges
  kMaxIterations,  // every solver stops at its iteration cap
  kEither,         // a converged answer or a reported failure, by solver
  kNotConverged,   // no solver may claim convergence
};

// One extreme input. The structure, forces and start are built per test from the functions.
struct ExtremeCase {
  std::string name;
  std::function<Structure()> structure;
  std::function<Eigen::VectorXd(const Structure&)> forces;
  std::function<Positions(const Structure&)> start;  // null: the structure's start
  std::function<void(EquilibriumSolverOptions*)> options;  // null: registry defaults
  Expect expect = Expect::kEither;
  // Uniform actuation of the six-strut ball: a converged answer is the expanded octahedron.
  bool octahedron = false;
  // A converged answer must be Newton's (same cable lengths): the equilibrium is unique near
  // the start.
  bool same_as_newton = false;
  // Solvers (SolverSpec labels) excused from `expect`: known weaknesses, reported, that end in a
  // reported failure (still checked by ExpectWellFormed).
  std::vector<std::string> may_fail = {};
};

// gtest prints a parameter when its test fails: the case's name.
void PrintTo(const ExtremeCase& c, std::ostream* os) { *os << c.name; }

Eigen::VectorXd Uniform(const Structure& s, double force) {
  return Eigen::VectorXd::Constant(s.num_cables(), force);
}

Eigen::VectorXd OneAtFMax(const Structure& s) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(s.num_cables());
  f[0] = kForceMax;
  return f;
}

// Every third cable at f_max, the rest at 0: one cable ends on the slack branch (shorter than
// its rest length, where the energy is only C¹), and every solver converges there.
Eigen::VectorXd EveryThirdAtFMax(const Structure& s) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(s.num_cables());
  for (int c = 0; c < s.num_cables(); c += 3) f[c] = kForceMax;
  return f;
}

// Every other cable at 200 N (far beyond f_max), the rest at 0: six cables slack at DR's
// equilibrium, which Newton and Ceres do not reach from the icosahedron.
Eigen::VectorXd FarBeyondFMaxOnHalf(const Structure& s) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(s.num_cables());
  for (int c = 0; c < s.num_cables(); c += 2) f[c] = 200.0;
  return f;
}

void CapIterationsAtOne(EquilibriumSolverOptions* o) {
  o->dr.max_iterations = 1;
  o->newton.max_iterations = 1;
  o->ceres.max_energy_iterations = 1;
  o->ceres.max_polish_iterations = 1;
}

std::vector<ExtremeCase> Cases() {
  const auto ball = [] { return SixStrutBall(); };
  const auto soft_ball = [] { return ScaleStiffness(SixStrutBall(), 1e-6); };
  const auto stiff_ball = [] { return ScaleStiffness(SixStrutBall(), 1e6); };
  const auto prism = [] { return RegularPrism(); };
  const auto soft_prism = [] { return ScaleStiffness(RegularPrism(), 1e-6); };
  const auto stiff_prism = [] { return ScaleStiffness(RegularPrism(), 1e6); };
  const auto zero = [](const Structure& s) { return Uniform(s, 0.0); };
  const auto f_max = [](const Structure& s) { return Uniform(s, kForceMax); };
  const auto ten = [](const Structure& s) { return Uniform(s, 10.0); };
  // Two cable-connected nodes (of different rods) 1e-9 m apart, or exactly coincident.
  const auto cable_ends_apart = [](double distance) {
    return [distance](const Structure& s) {
      return StartWithNodesApart(s, FirstCable(s).node_a, FirstCable(s).node_b, distance);
    };
  };
  // The two ends of rod 0 1e-9 m apart (Solve puts them back at R0 along that direction).
  const auto rod_ends_apart = [](const Structure& s) {
    return StartWithNodesApart(s, s.rod(0).node_a, s.rod(0).node_b, 1e-9);
  };
  // Huge stiffness with tolerances above the rounding floor of its forces (~4e-8 N: tensions
  // of ~4e7 N at double precision) and a DR time step inside its stability limit.
  const auto above_rounding_floor = [](EquilibriumSolverOptions* o) {
    o->dr.time_step = 2e-5;
    o->dr.residual_tolerance = 1e-3;
    o->newton.residual_tolerance = 1e-6;
    o->ceres.residual_tolerance = 1e-6;
  };
  using E = Expect;
  return {
      {"BallAllForcesZero", ball, zero, nullptr, nullptr, E::kConverged, true, true},
      {"BallAllForcesAtFMax", ball, f_max, nullptr, nullptr, E::kConverged, true, true},
      {"BallOneCableAtFMaxRestZero", ball, OneAtFMax, nullptr, nullptr, E::kConverged, false, true},
      {"BallEveryThirdCableAtFMaxOneSlack", ball, EveryThirdAtFMax, nullptr, nullptr,
       E::kConverged, false, true},
      {"BallHalfTheCablesFarBeyondFMaxSixSlack", ball, FarBeyondFMaxOnHalf, nullptr, nullptr,
       E::kEither},
      {"BallCableEndsOneNanometreApart", ball, ten, cable_ends_apart(1e-9), nullptr,
       E::kConverged, true, true},
      {"BallCableEndsOneNanometreApartUnactuated", ball, zero, cable_ends_apart(1e-9), nullptr,
       E::kConverged, true, true},
      // DR's adaptive time step is set by the stiffest node, and a tensioned cable of near-zero
      // length has geometric stiffness T/l -> infinity: the step collapses and DR stalls
      // (100,000 iterations at 239 N; uniform masses converge in 947).
      {"BallCableEndsCoincident", ball, ten, cable_ends_apart(0.0), nullptr, E::kConverged, true,
       true, {"dr_adaptive_time_step"}},
      {"BallRodEndsOneNanometreApart", ball, ten, rod_ends_apart, nullptr, E::kConverged, true,
       true},
      // DR stops at once: the start's residual (1.5e-5 N) is already below its 1e-4 N.
      {"BallStiffnessTimes1e-6AllForcesZero", soft_ball, zero, nullptr, nullptr, E::kConverged},
      {"BallStiffnessTimes1e-6AllForcesAtFMax", soft_ball, f_max, nullptr, nullptr, E::kEither,
       true},
      {"BallStiffnessTimes1e-6OneCableAtFMax", soft_ball, OneAtFMax, nullptr, nullptr,
       E::kEither},
      {"BallStiffnessTimes1e6AllForcesZero", stiff_ball, zero, nullptr, nullptr, E::kEither, true},
      {"BallStiffnessTimes1e6AllForcesAtFMax", stiff_ball, f_max, nullptr, nullptr, E::kEither,
       true},
      {"BallStiffnessTimes1e6OneCableAtFMax", stiff_ball, OneAtFMax, nullptr, nullptr,
       E::kEither},
      {"BallStiffnessTimes1e6AboveTheRoundingFloor", stiff_ball, f_max, nullptr,
       above_rounding_floor, E::kConverged, true, true},
      {"BallIterationCapOfOne", ball, ten, nullptr, CapIterationsAtOne, E::kMaxIterations},
      // Finite but absurd: tensions of 1e300 N overflow every solver's arithmetic.
      {"BallAllForcesAt1e300", ball, [](const Structure& s) { return Uniform(s, 1e300); },
       nullptr, nullptr, E::kEither},
      {"PrismAllForcesZero", prism, zero, nullptr, nullptr, E::kConverged, false, true},
      {"PrismAllForcesAtFMax", prism, f_max, nullptr, nullptr, E::kConverged, false, true},
      {"PrismCableEndsOneNanometreApart", prism, ten, cable_ends_apart(1e-9), nullptr,
       E::kConverged, false, true},
      {"PrismRodEndsOneNanometreApart", prism, ten, rod_ends_apart, nullptr, E::kConverged,
       false, true},
      // Tensions of ~1e-4 N, DR's tolerance: DR stops short of Newton's equilibrium.
      {"PrismStiffnessTimes1e-6AllForcesZero", soft_prism, zero, nullptr, nullptr,
       E::kConverged},
      // Constant-force cables, almost no elasticity: the energy Σ f·l falls all the way to the
      // collapse (the three rods folded onto one line, the six polygon cables at zero length,
      // pulling in no direction: residual exactly 0 without their forces). No solver may call
      // that converged (DR with the adaptive time step reached it; Solve reports it kDiverged).
      {"PrismStiffnessTimes1e-6AllForcesAtFMax", soft_prism, f_max, nullptr, nullptr,
       E::kNotConverged},
      {"PrismStiffnessTimes1e6AllForcesAtFMax", stiff_prism, f_max, nullptr, nullptr,
       E::kEither},
      {"PrismIterationCapOfOne", prism, ten, nullptr, CapIterationsAtOne, E::kMaxIterations},
  };
}

class ExtremeInput
    : public ::testing::TestWithParam<std::tuple<SolverSpec, ExtremeCase>> {};

TEST_P(ExtremeInput, EndsConvergedBelowTheToleranceOrWithAReportedFailureAndNoNaN) {
  const SolverSpec& spec = std::get<0>(GetParam());
  const std::string& name = spec.name;
  const ExtremeCase& c = std::get<1>(GetParam());
  EquilibriumSolverOptions options;
  if (c.options) c.options(&options);
  const auto solver = spec.Make(options);
  const Structure structure = c.structure();
  const Eigen::VectorXd forces = c.forces(structure);
  SolveOptions solve_options{.time_limit_s = kCaseTimeLimit};
  if (c.start) solve_options.start = c.start(structure);
  const EquilibriumResult r = solver->Solve(structure, forces, solve_options);
  SCOPED_TRACE(r.BriefReport());
  ExpectWellFormed(structure, r, Tolerance(name, options));
  const bool excused =
      std::find(c.may_fail.begin(), c.may_fail.end(), spec.label) != c.may_fail.end();
  switch (excused ? Expect::kEither : c.expect) {
    case Expect::kConverged:
      EXPECT_TRUE(r.converged());
      break;
    case Expect::kMaxIterations:
      EXPECT_EQ(r.termination, EquilibriumTermination::kMaxIterations);
      break;
    case Expect::kNotConverged:
      EXPECT_FALSE(r.converged());
      break;
    case Expect::kEither:
      break;
  }
  if (!r.converged()) return;
  // DR's 1e-4 N tolerance leaves the nodes ~1e-6 m from the equilibrium (dynamic_relaxation.h).
  const double length_tolerance = name == "dr" ? 2e-5 : 1e-7;
  if (c.octahedron) {
    const double expected = ExpandedOctahedronCableLength(structure.rod(0).length);
    EXPECT_NEAR(r.cable_lengths.minCoeff(), expected, length_tolerance);
    EXPECT_NEAR(r.cable_lengths.maxCoeff(), expected, length_tolerance);
  }
  if (c.same_as_newton && name != "newton") {
    const EquilibriumResult reference =
        MakeEquilibriumSolver("newton", options)->Solve(structure, forces, solve_options);
    ASSERT_TRUE(reference.converged()) << reference.BriefReport();
    EXPECT_LE((r.cable_lengths - reference.cable_lengths).cwiseAbs().maxCoeff(),
              length_tolerance);
  }
}

std::string CaseName(const ::testing::TestParamInfo<ExtremeInput::ParamType>& info) {
  std::string name = std::get<0>(info.param).label + "_" + std::get<1>(info.param).name;
  for (char& ch : name) {
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(EverySolver, ExtremeInput,
                         ::testing::Combine(::testing::ValuesIn(Solvers()),
                                            ::testing::ValuesIn(Cases())),
                         CaseName);

// The premise of the slack cases: at the equilibrium, cables shorter than their rest length pull
// with their actuation force alone (eq. (9)'s slack branch); `expected` of them at least.
void ExpectSlackCables(const std::string& solver, const Eigen::VectorXd& forces, int expected) {
  const Structure ball = SixStrutBall();
  const EquilibriumResult r = MakeEquilibriumSolver(solver)->Solve(ball, forces);
  ASSERT_TRUE(r.converged()) << r.BriefReport();
  int slack = 0;
  for (int c = 0; c < ball.num_cables(); ++c) {
    if (r.cable_lengths[c] < ball.cable(c).rest_length) {
      ++slack;
      EXPECT_EQ(r.cable_tensions[c], forces[c]) << ball.CableLabel(c);
    }
  }
  EXPECT_GE(slack, expected);
}

TEST(ExtremeInputCases, EveryThirdCableAtFMaxLeavesACableSlack) {
  ExpectSlackCables("newton", EveryThirdAtFMax(SixStrutBall()), 1);
}

TEST(ExtremeInputCases, HalfTheCablesFarBeyondFMaxLeaveSixCablesSlack) {
  ExpectSlackCables("dr", FarBeyondFMaxOnHalf(SixStrutBall()), 6);
}

// Huge stiffness puts the residual's rounding floor (~4e-8 N) above the 1e-9 N tolerance: the
// Levenberg-Marquardt polish stalls (its trust region collapses) long before its iteration cap.
// That is a failure of the solver, not the cap: kFailed, with Ceres' reason in the message.
TEST(ExtremeInputCeres, ReportsAStalledPolishAsFailedNotAsTheIterationCap) {
  const std::vector<std::string> names = EquilibriumSolverNames();
  if (std::find(names.begin(), names.end(), "ceres") == names.end()) {
    GTEST_SKIP() << "built without Ceres";
  }
  const Structure stiff = ScaleStiffness(SixStrutBall(), 1e6);
  const EquilibriumResult r =
      MakeEquilibriumSolver("ceres")->Solve(stiff, Uniform(stiff, 0.0), {.time_limit_s = 20});
  EXPECT_EQ(r.termination, EquilibriumTermination::kFailed) << r.BriefReport();
  EXPECT_NE(r.message.find("Levenberg-Marquardt stopped"), std::string::npos) << r.message;
  EXPECT_LT(r.iterations, CeresSolverOptions{}.max_energy_iterations);
}

// A solver that claims convergence at fixed positions, whatever they are.
class ClaimsConvergence : public EquilibriumSolver {
 public:
  explicit ClaimsConvergence(Positions positions) : positions_(std::move(positions)) {}
  std::string Name() const override { return "claims-convergence"; }

 protected:
  EquilibriumResult DoSolve(const Structure&, const Eigen::VectorXd&, const Positions&,
                            const SolveControl&) const override {
    EquilibriumResult r;
    r.termination = EquilibriumTermination::kConverged;
    r.message = "converged";
    r.positions = positions_;
    return r;
  }

 private:
  Positions positions_;
};

// The 3-prism collapsed onto its axis: every bottom node at the origin, every top node R0 above
// it. The vertical cables and the rods balance along the axis; the six polygon cables have zero
// length, so their 45 N have no direction and CableForces leaves them out: residual 0 N.
TEST(EquilibriumSolverSolve, ReportsAConvergedClaimWithAPullingZeroLengthCableAsDegenerated) {
  const Structure prism = RegularPrism();
  const double rod_length = prism.rod(0).length;
  Positions collapsed = Positions::Zero(3, prism.num_nodes());
  for (const Rod& rod : prism.rods()) collapsed(2, rod.node_b) = rod_length;
  const Eigen::VectorXd forces = Uniform(prism, kForceMax);
  ASSERT_EQ(MaxResidualForce(prism, collapsed, forces), 0.0);
  const EquilibriumResult r = ClaimsConvergence(collapsed).Solve(prism, forces);
  EXPECT_EQ(r.termination, EquilibriumTermination::kDiverged);
  EXPECT_EQ(r.message.rfind("the geometry degenerated: " + prism.CableLabel(0) +
                                " has coincident ends while it pulls with 45 N",
                            0),
            0u)
      << r.message;
  EXPECT_TRUE(r.positions.allFinite());
  // Unactuated and slack, a zero-length cable carries nothing: that claim stands.
  const EquilibriumResult unloaded =
      ClaimsConvergence(collapsed).Solve(prism, Eigen::VectorXd::Zero(prism.num_cables()));
  EXPECT_TRUE(unloaded.converged()) << unloaded.BriefReport();
}

// ---- Near-degenerate starts: the projection onto the rod lengths -------------------------------

TEST(ProjectOntoRodLengths, PutsRodEndsOneNanometreApartBackAtFullLengthAlongTheirAxis) {
  // 1e-9 m on the ball; 1e-170 m on a ball of 1e-160 m rods, where the squared separation
  // underflows to 0 (a plain normalisation would leave the rod at zero length).
  for (const double scale : {1.0, 1e-160}) {
    SCOPED_TRACE(scale);
    const Structure ball = SixStrutBall({.rod_length = 0.69 * scale, .rest_length = 0.341 * scale});
    const Rod& rod = ball.rod(0);
    const double distance = 1e-9 * scale;
    Positions x = ball.initial_positions();
    x.col(rod.node_b) = x.col(rod.node_a) + Eigen::Vector3d(0, distance, 0);
    const Eigen::Vector3d mid = 0.5 * (x.col(rod.node_a) + x.col(rod.node_b));
    ProjectOntoRodLengths(ball, &x);
    ASSERT_TRUE(x.allFinite());
    // Measured with stableNorm: squares of 1e-160 m lengths are subnormal.
    const Eigen::Vector3d axis = x.col(rod.node_b) - x.col(rod.node_a);
    EXPECT_NEAR(axis.stableNorm() / rod.length, 1.0, 1e-15);
    EXPECT_NEAR(axis.y() / axis.stableNorm(), 1.0, 1e-15);  // along the separation, a to b
    EXPECT_LT((0.5 * (x.col(rod.node_a) + x.col(rod.node_b)) - mid).stableNorm() / rod.length,
              1e-15);
  }
}

TEST(ProjectOntoRodLengths, RefusesCoincidentRodEndsNamingTheRod) {
  const Structure ball = SixStrutBall();
  Positions x = ball.initial_positions();
  x.col(ball.rod(2).node_b) = x.col(ball.rod(2).node_a);
  try {
    ProjectOntoRodLengths(ball, &x);
    FAIL() << "coincident rod ends were projected";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(ball.RodLabel(2) + ": end nodes 0 m apart; must be more than 1e-12", 0),
              0u)
        << what;
  }
}

TEST(ProjectOntoRodLengths, RefusesCoordinatesWhoseRoundingSwallowsTheRod) {
  const Structure ball = SixStrutBall();
  // At 1e17 m the spacing of doubles is 16 m: a 0.69 m rod cannot be represented.
  const Positions x0 = (ball.initial_positions().array() + 1e17).matrix();
  Positions x = x0;
  x.col(ball.rod(0).node_b) += Eigen::Vector3d(64, 0, 0);  // ends apart, so a direction exists
  try {
    ProjectOntoRodLengths(ball, &x);
    FAIL() << "a rod swallowed by rounding was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot be put at its length 0.69 m"), std::string::npos) << what;
    EXPECT_NE(what.find("nearer the origin"), std::string::npos) << what;
  }
}

class EverySolverExtreme : public ::testing::TestWithParam<SolverSpec> {};

TEST_P(EverySolverExtreme, RefusesAStartWithCoincidentRodEndsNamingTheRod) {
  const auto solver = GetParam().Make();
  const Structure ball = SixStrutBall();
  const Positions start = StartWithNodesApart(ball, ball.rod(1).node_a, ball.rod(1).node_b, 0.0);
  try {
    solver->Solve(ball, Uniform(ball, 10.0), {.start = start});
    FAIL() << "a start with a zero-length rod was solved";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("start configuration: " + ball.RodLabel(1) + ": end nodes 0 m apart", 0),
              0u)
        << what;
  }
}

TEST_P(EverySolverExtreme, RefusesAStartSoFarFromTheOriginThatItsRodsVanish) {
  const auto solver = GetParam().Make();
  const Structure ball = SixStrutBall();
  // 1e17 m: doubles there are 16 m apart, and every 0.69 m rod rounds to a point.
  const Positions start = (ball.initial_positions().array() + 1e17).matrix();
  try {
    solver->Solve(ball, Uniform(ball, 10.0), {.start = start});
    FAIL() << "a start whose rods vanish in rounding was solved";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("start configuration: rod ", 0), 0u) << what;
  }
}

// ---- Wall-clock limits ------------------------------------------------------------------------

TEST_P(EverySolverExtreme, EndsATinyTimeLimitWithTimeLimitOrConverged) {
  const auto solver = GetParam().Make();
  const Structure ball = SixStrutBall();
  // ~900 DR iterations, 4 Newton steps, ~50 Ceres iterations with no limit.
  const Eigen::VectorXd forces = Eigen::VectorXd::LinSpaced(24, 0.0, kForceMax);
  const EquilibriumResult r = solver->Solve(ball, forces, {.time_limit_s = 1e-6});
  SCOPED_TRACE(r.BriefReport());
  EXPECT_TRUE(r.positions.allFinite());
  EXPECT_FALSE(r.message.empty());
  if (GetParam().label == "dr") {
    // DR looks at the clock every 64 iterations; 64 iterations take far longer than 1 µs. (With
    // stiffness masses or the adaptive step it may converge within the first 64.)
    EXPECT_EQ(r.termination, EquilibriumTermination::kTimeLimit);
    EXPECT_EQ(r.iterations, 63);
  } else {
    EXPECT_TRUE(r.termination == EquilibriumTermination::kTimeLimit || r.converged());
  }
  if (r.termination == EquilibriumTermination::kTimeLimit) {
    // The latest configuration, not an equilibrium: the residual says how far it is.
    EXPECT_GT(r.residual, Tolerance(GetParam().name, {}));
    EXPECT_LE(r.max_rod_length_error, 1e-9);
  }
}

TEST_P(EverySolverExtreme, RefusesATimeLimitThatIsNotPositiveNamingTheField) {
  const auto solver = GetParam().Make();
  const Structure ball = SixStrutBall();
  for (double limit : {0.0, -1.0, -std::numeric_limits<double>::infinity(),
                       std::numeric_limits<double>::quiet_NaN()}) {
    SCOPED_TRACE(limit);
    try {
      solver->Solve(ball, Uniform(ball, 10.0), {.time_limit_s = limit});
      FAIL() << "time_limit_s = " << limit << " was accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("time_limit_s = ", 0), 0u) << what;
      EXPECT_NE(what.find("must be > 0"), std::string::npos) << what;
    }
  }
  EXPECT_TRUE(solver->Solve(ball, Uniform(ball, 10.0),
                            {.time_limit_s = std::numeric_limits<double>::infinity()})
                  .converged());
}

// ---- A sweep of random force vectors ------------------------------------------------------------

// 250 vectors uniform in [0, f_max]^24 and 250 with each force exactly 0, exactly f_max or
// uniform (probability 1/4, 1/4, 1/2), as bench/solver_sweep_benchmark.cc draws them (which
// found no failure in 10,000 of each): every solve converges below the tolerance, nothing is
// NaN, and the score is Newton's to within DR's accuracy.
TEST_P(EverySolverExtreme, ConvergesOnFiveHundredRandomForceVectorsWithoutANaN) {
  const EquilibriumSolverOptions options;
  const auto solver = GetParam().Make(options);
  const auto newton = MakeEquilibriumSolver("newton", options);
  const Structure ball = SixStrutBall();
  std::mt19937_64 rng(20240611);
  auto unit = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  int failures = 0, nan_results = 0;
  double worst_score_difference = 0;
  for (int v = 0; v < 500; ++v) {
    Eigen::VectorXd forces(ball.num_cables());
    for (int c = 0; c < ball.num_cables(); ++c) {
      if (v < 250) {
        forces[c] = kForceMax * unit();
      } else {
        const double kind = unit();
        forces[c] = kind < 0.25 ? 0.0 : kind < 0.5 ? kForceMax : kForceMax * unit();
      }
    }
    const EquilibriumResult r = solver->Solve(ball, forces, {.time_limit_s = kCaseTimeLimit});
    nan_results += r.positions.hasNaN() || r.cable_lengths.hasNaN() ||
                   r.cable_tensions.hasNaN() || std::isnan(r.residual);
    if (!r.converged() || !(r.residual <= Tolerance(GetParam().name, options))) {
      ++failures;
      ADD_FAILURE() << "vector " << v << ": " << r.BriefReport();
      continue;
    }
    if (GetParam().name != "newton") {
      const EquilibriumResult reference = newton->Solve(ball, forces);
      ASSERT_TRUE(reference.converged()) << "vector " << v << ": " << reference.BriefReport();
      worst_score_difference =
          std::max(worst_score_difference, std::abs(Evaluate(ball, r.positions).score -
                                                    Evaluate(ball, reference.positions).score));
    }
  }
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(nan_results, 0);
  // DR at 1e-4 N: ~3.5e-3 m/N × 1e-4 N (dynamic_relaxation.h); the measured worst is 3e-6 m.
  EXPECT_LE(worst_score_difference, GetParam().name == "dr" ? 1e-5 : 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Registry, EverySolverExtreme,
                         ::testing::ValuesIn(Solvers()),
                         [](const auto& info) { return info.param.label; });

}  // namespace
}  // namespace tensegrity
