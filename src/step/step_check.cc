#include "step/step_check.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "formfind/internal/format.h"
#include "formfind/statics.h"
#include "formfind/landing.h"
#include "step/landing_prediction.h"
#include "optim/implicit_gradient.h"
#include "optim/internal/shape_metric.h"
#include "optim/newton_solver.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Fmt(double value) { return internal::FormatNumber(value, 4); }

void CheckPositions(const Structure& structure, const Positions& positions,
                    const std::string& who) {
  if (positions.cols() != structure.num_nodes()) {
    throw std::invalid_argument(who + ": " + std::to_string(positions.cols()) +
                                " node positions for " + std::to_string(structure.num_nodes()) +
                                " nodes; must be one per node");
  }
  if (!positions.allFinite()) {
    throw std::invalid_argument(who + ": a node coordinate is not finite; all must be");
  }
}

// The largest distance a node moved between two configurations of the same gauge, m.
double LargestNodeMove(const Positions& a, const Positions& b) {
  return (a - b).colwise().norm().maxCoeff();
}

// The shape metric of the stability margin at one configuration: B maps the free tangent
// coordinates to node displacements (3 · #nodes × m), Q is an orthonormal basis of the rigid node
// motions (3 · #nodes × 6); M = Bᵀ (I − Q Qᵀ) B.
struct ShapeMetric {
  Eigen::MatrixXd node_map;
  Eigen::MatrixXd rigid;
  ShapeMetric(const Structure& structure, const Positions& positions, const TangentSpace& tangent) {
    const int m = tangent.reduced_dimension();
    const int n = structure.num_nodes();
    node_map = Eigen::MatrixXd::Zero(3 * n, m);
    const std::vector<int>& index = tangent.reduced_index();
    for (int i = 0; i < n; ++i) {
      const int r = structure.RodOfNode(i);
      const Eigen::Matrix<double, 3, 5> jacobian = tangent.NodeJacobian(structure, i);
      for (int k = 0; k < 5; ++k) {
        const int j = index[5 * r + k];
        if (j >= 0) node_map.block<3, 1>(3 * i, j) = jacobian.col(k);
      }
    }
    rigid = internal::RigidDisplacementBasis(positions);
  }
  Eigen::MatrixXd Matrix() const {
    const Eigen::MatrixXd qb = rigid.transpose() * node_map;
    return node_map.transpose() * node_map - qb.transpose() * qb;
  }
  Eigen::VectorXd Apply(const Eigen::VectorXd& v) const {
    Eigen::VectorXd x = node_map * v;
    x -= rigid * (rigid.transpose() * x);
    return node_map.transpose() * x;
  }
};

// The gauge-independent stability margin (see StabilityMargin): the smallest generalised
// eigenvalue of H v = μ M v, exactly (dense). `vector`, when not null, receives its eigenvector.
double MarginFromHessian(const Structure& structure, const Positions& positions,
                         const TangentSpace& tangent, const Eigen::MatrixXd& hessian,
                         Eigen::VectorXd* vector = nullptr) {
  if (tangent.reduced_dimension() == 0) return kNaN;
  const ShapeMetric shape(structure, positions, tangent);
  return internal::SmallestGeneralizedEigenvalue(hessian, shape.Matrix(), vector);
}

// The same margin by inverse iteration (v ← H⁻¹ M v, Rayleigh quotient) with the factor of a
// positive definite H, warm-started from `vector` (the previous point's eigenvector, updated):
// along a path the eigenvector moves little, and near a fold (μ → 0) the iteration converges
// fastest. Stops when the quotient changes by less than `relative_tolerance`.
double MarginByInverseIteration(const Structure& structure, const Positions& positions,
                                const TangentSpace& tangent, const Eigen::MatrixXd& hessian,
                                const Eigen::LLT<Eigen::MatrixXd>& factor, Eigen::VectorXd* vector,
                                double relative_tolerance = 1e-4, int max_iterations = 20) {
  if (tangent.reduced_dimension() == 0 || vector->size() != tangent.reduced_dimension())
    return kNaN;
  const ShapeMetric shape(structure, positions, tangent);
  Eigen::VectorXd v = *vector;
  double quotient = kNaN;
  for (int k = 0; k < max_iterations; ++k) {
    const Eigen::VectorXd mv = shape.Apply(v);
    const double norm = std::sqrt(std::max(v.dot(mv), 0.0));
    if (!(norm > 0)) return kNaN;
    v /= norm;
    const double next = v.dot(hessian * v);
    if (std::abs(next - quotient) <= relative_tolerance * std::abs(next)) {
      quotient = next;
      break;
    }
    quotient = next;
    v = factor.solve(shape.Apply(v));
  }
  *vector = v;
  // A Rayleigh quotient is never below the smallest eigenvalue; Sylvester's law certifies it is
  // within 0.1 % above: H − 0.999 μ M positive definite means μ₁ > 0.999 μ. Else: exactly.
  const Eigen::LLT<Eigen::MatrixXd> certificate(hessian - (1 - 1e-3) * quotient * shape.Matrix());
  if (std::isfinite(quotient) && certificate.info() == Eigen::Success) return quotient;
  return MarginFromHessian(structure, positions, tangent, hessian, vector);
}

// The ramp's Newton system at one point: gradient, reduced Hessian and its Cholesky factor.
struct Linearisation {
  RodConfiguration configuration;
  Positions positions;
  Positions node_gradient;
  double residual = kInf;
  std::unique_ptr<TangentSpace> tangent;
  Eigen::VectorXd gradient;  // reduced
  Eigen::MatrixXd hessian;   // reduced, dense
  Eigen::LLT<Eigen::MatrixXd> llt;
  bool positive_definite = false;
};

class RampSystem {
 public:
  RampSystem(const Structure& structure, const Eigen::VectorXd& start, const Eigen::VectorXd& end)
      : structure_(structure), start_(start), delta_(end - start) {}

  Eigen::VectorXd Actuation(double lambda) const { return start_ + lambda * delta_; }

  // Gradient, Hessian and factorisation at (configuration, λ). Reuses `out`'s storage.
  void Linearise(double lambda, RodConfiguration configuration, Linearisation* out) const {
    Gradient(lambda, std::move(configuration), out);
    AddHessian(out);
  }

  // Linearise at the point where `out` holds the Gradient (at the λ of the last Gradient call):
  // only the Hessian and its factor are computed (the same values as Linearise there).
  void AddHessian(Linearisation* out) const {
    ReducedHessianDenseInto(structure_, actuation_, out->positions, out->node_gradient,
                            out->configuration, *out->tangent, &out->hessian);
    out->llt.compute(out->hessian);
    out->positive_definite = out->llt.info() == Eigen::Success && out->hessian.allFinite();
  }

  // dq/dλ = −H⁻¹ ∂g/∂λ at a linearised point (reduced coordinates), ∂g/∂λ = Σ_c ΔF_c ∇_q l_c.
  Eigen::VectorXd Tangent(const Linearisation& at) const {
    Positions length_gradient = Positions::Zero(3, structure_.num_nodes());
    for (int c = 0; c < structure_.num_cables(); ++c) {
      const Cable& cable = structure_.cable(c);
      const Eigen::Vector3d d = at.positions.col(cable.node_b) - at.positions.col(cable.node_a);
      const double length = d.norm();
      if (!(length > 0)) continue;
      const Eigen::Vector3d g = (delta_[c] / length) * d;
      length_gradient.col(cable.node_b) += g;
      length_gradient.col(cable.node_a) -= g;
    }
    const Eigen::VectorXd rhs =
        at.tangent->Reduce(at.tangent->PullBack(structure_, length_gradient));
    return -at.llt.solve(rhs);
  }

  // Gradient only (no Hessian) at (configuration, λ): the chord iterations' evaluation. Reuses
  // `out`'s storage (and the actuation buffer of this system: not thread-safe, one per ramp).
  void Gradient(double lambda, RodConfiguration configuration, Linearisation* out) const {
    actuation_.resize(start_.size());
    actuation_ = start_ + lambda * delta_;
    out->configuration = std::move(configuration);
    NodePositions(structure_, out->configuration, &out->positions);
    EnergyAndNodeGradient(structure_, actuation_, out->positions, &out->node_gradient);
    out->residual = MaxResidualFromNodeGradient(structure_, out->configuration, out->node_gradient);
    if (out->tangent) {
      out->tangent->Rebuild(structure_, out->configuration);
    } else {
      out->tangent = std::make_unique<TangentSpace>(structure_, out->configuration);
    }
    out->tangent->PullBackReduced(structure_, out->node_gradient, &out->gradient);
    out->positive_definite = false;
  }

  // Newton corrector at λ from `start`: chord iterations with the Hessian factorised at `start`
  // while they contract the residual at least twofold (the factor refreshed at the iterate when
  // their rate would not reach the tolerance within max_iterations), full Newton steps otherwise.
  // On success `out` is linearised (Hessian and factor) at the converged point. Returns the
  // iterations used, or −1 when it did not converge (or met a Hessian that is not positive
  // definite: the iterate left the stable branch).
  int Correct(double lambda, const RodConfiguration& start, double tolerance, int max_iterations,
              Linearisation* out) const {
    Linearise(lambda, start, out);
    if (!std::isfinite(out->residual)) return -1;
    if (out->residual <= tolerance) return out->positive_definite ? 0 : -1;
    if (!out->positive_definite) return -1;
    chord_ = out->llt;
    const Eigen::LLT<Eigen::MatrixXd>& chord = chord_;
    bool full = true;  // `out` holds a factor at the current iterate
    bool use_chord = true;
    double last_residual = out->residual;
    Eigen::VectorXd& step = step_;
    Eigen::VectorXd& expanded = expanded_;
    for (int iteration = 1; iteration <= max_iterations; ++iteration) {
      step = out->gradient;
      ((full && !use_chord) ? out->llt : chord).solveInPlace(step);
      step = -step;
      if (!step.allFinite()) return -1;
      out->tangent->Expand(step, &expanded);
      // Refuse steps that turn a rod by more than half a radian: far from the branch.
      for (int r = 0; r < structure_.num_rods(); ++r) {
        if (expanded.segment<2>(5 * r + 3).norm() > 0.5) return -1;
      }
      RodConfiguration next = out->tangent->Retract(out->configuration, expanded);
      if (use_chord) {
        Gradient(lambda, std::move(next), out);
        full = false;
        if (!std::isfinite(out->residual)) return -1;
        if (out->residual <= tolerance) {
          AddHessian(out);
          return out->positive_definite ? iteration : -1;
        }
        if (out->residual > 0.5 * last_residual) {
          use_chord = false;
          AddHessian(out);
          full = true;
          if (!out->positive_definite) return -1;
        } else if (out->residual *
                       std::pow(out->residual / last_residual, max_iterations - iteration) >
                   tolerance) {
          // Contracting, but too slowly to reach the tolerance within the iterations left (a
          // steep predictor's chord, twofold an iteration from far off): the chord's factor is
          // refreshed here, else the step would be rejected and halved although its corrector
          // converges (one step_benchmark run of seed4.json: 2,226 such failures of 35,162
          // corrector calls, none left).
          AddHessian(out);
          if (!out->positive_definite) return -1;
          chord_ = out->llt;
        }
      } else {
        Linearise(lambda, std::move(next), out);
        full = true;
        if (!std::isfinite(out->residual)) return -1;
        if (out->residual <= tolerance) return out->positive_definite ? iteration : -1;
        if (!out->positive_definite) return -1;
      }
      last_residual = out->residual;
    }
    return -1;
  }

  // Chord iterations at λ from `start` with the inverse of a reduced Hessian from elsewhere
  // (`inverse`, of a tangent space with the reduced pattern `pattern`: a nearby structure's
  // equilibrium at a nearby λ), while they contract the residual at least twofold; on success
  // `out` is linearised at the converged point as in Correct. Returns the iterations, or −1 (no
  // contraction, another pattern, not stable). (An explicit inverse: a warm point's chord serves
  // every sample, and its product is 8 times faster than the two triangular solves at n = 24.)
  int CorrectWithInverse(double lambda, const RodConfiguration& start,
                         const Eigen::MatrixXd& inverse, const std::vector<int>& pattern,
                         double tolerance, int max_iterations, Linearisation* out) const {
    Gradient(lambda, start, out);
    if (!std::isfinite(out->residual) || out->tangent->reduced_index() != pattern) return -1;
    double last_residual = out->residual;
    for (int iteration = 0; iteration <= max_iterations; ++iteration) {
      if (out->residual <= tolerance) {
        AddHessian(out);
        return out->positive_definite ? iteration : -1;
      }
      if (iteration == max_iterations) break;
      Eigen::VectorXd& step = step_;
      step.noalias() = -inverse * out->gradient;
      if (!step.allFinite()) return -1;
      Eigen::VectorXd& expanded = expanded_;
      out->tangent->Expand(step, &expanded);
      for (int r = 0; r < structure_.num_rods(); ++r) {
        if (expanded.segment<2>(5 * r + 3).norm() > 0.5) return -1;
      }
      Gradient(lambda, out->tangent->Retract(out->configuration, expanded), out);
      if (!std::isfinite(out->residual) || out->residual > 0.5 * last_residual) return -1;
      if (out->tangent->reduced_index() != pattern) return -1;
      last_residual = out->residual;
    }
    return -1;
  }

  RodConfiguration Predict(const Linearisation& at, const Eigen::VectorXd& tangent,
                           double h) const {
    return at.tangent->Retract(at.configuration, at.tangent->Expand(h * tangent));
  }

  const Structure& structure() const { return structure_; }

 private:
  const Structure& structure_;
  Eigen::VectorXd start_, delta_;
  // Scratch of the corrector (no allocation per iteration): the actuation at the current λ, the
  // chord factor, the step in reduced and in full tangent coordinates.
  mutable Eigen::VectorXd actuation_;
  mutable Eigen::LLT<Eigen::MatrixXd> chord_;
  mutable Eigen::VectorXd step_, expanded_;
};

// One accepted point with what the path needs from it.
struct PathState {
  double lambda = 0;
  Linearisation lin;
  Eigen::VectorXd tangent;
  Evaluation evaluation;
};

// The reduced gradient of the score's active (face, edge) distance, dotted with the tangent.
double ScoreSlope(const Structure& structure, const PathState& state) {
  if (state.evaluation.face < 0) return kNaN;
  Positions node_gradient;
  EdgeDistanceFunction(state.evaluation.face, state.evaluation.edge)
      .Evaluate(structure, state.lin.positions, &node_gradient);
  const Eigen::VectorXd gradient =
      state.lin.tangent->Reduce(state.lin.tangent->PullBack(structure, node_gradient));
  return gradient.dot(state.tangent);
}

}  // namespace

// ---- Standing -----------------------------------------------------------------------------------

StandingResult CheckStanding(const Structure& structure, const Positions& positions, int face,
                             double min_node_height) {
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (face < 0 || face >= faces) {
    throw std::invalid_argument("standing: face = " + std::to_string(face) + "; must be in [0, " +
                                std::to_string(faces - 1) + "]");
  }
  if (!std::isfinite(min_node_height)) {
    throw std::invalid_argument("standing: min_node_height = " + Fmt(min_node_height) +
                                " m; must be finite");
  }
  CheckPositions(structure, positions, "standing");
  const Face& f = structure.closed_faces()[face];
  const Eigen::Vector3d a = positions.col(f.nodes[0]);
  Eigen::Vector3d normal = (positions.col(f.nodes[1]) - a).cross(positions.col(f.nodes[2]) - a);
  StandingResult result;
  result.face = face;
  const double size = normal.norm();
  if (!(size > 0)) {
    result.min_node_height = -kInf;
    return result;
  }
  normal /= size;
  const Eigen::Vector3d com = CenterOfMass(structure, positions);
  double com_height = normal.dot(com - a);
  if (com_height < 0) {
    normal = -normal;
    com_height = -com_height;
  }
  result.center_of_mass_height = com_height;
  result.min_node_height = kInf;
  for (int i = 0; i < structure.num_nodes(); ++i) {
    if (i == f.nodes[0] || i == f.nodes[1] || i == f.nodes[2]) continue;
    const double height = normal.dot(positions.col(i) - a);
    if (height < result.min_node_height) {
      result.min_node_height = height;
      result.lowest_node = i;
    }
  }
  result.standing = com_height > 0 && result.min_node_height >= min_node_height;
  return result;
}

// ---- Stability margin -------------------------------------------------------------------------

double StabilityMargin(const Structure& structure, const Eigen::VectorXd& actuation,
                       const Positions& positions) {
  ValidateActuation(structure, actuation);
  CheckPositions(structure, positions, "stability margin");
  const RodConfiguration configuration = RodConfigurationFromPositions(structure, positions);
  const Positions projected = NodePositions(structure, configuration);
  Positions node_gradient;
  EnergyAndNodeGradient(structure, actuation, projected, &node_gradient);
  const TangentSpace tangent(structure, configuration);
  const Eigen::MatrixXd hessian =
      ReducedHessianDense(structure, actuation, projected, node_gradient, configuration, tangent);
  return MarginFromHessian(structure, projected, tangent, hessian);
}

// ---- The ramp -----------------------------------------------------------------------------------

bool RampOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "ramp: " + m;
    return false;
  };
  if (!(initial_step > 0 && initial_step <= 1)) {
    return bad("initial_step = " + Fmt(initial_step) + "; must be in (0, 1]");
  }
  if (!(min_step > 0 && min_step <= initial_step)) {
    return bad("min_step = " + Fmt(min_step) + "; must be in (0, initial_step]");
  }
  if (!(max_step >= min_step && max_step <= 1)) {
    return bad("max_step = " + Fmt(max_step) + "; must be in [min_step, 1]");
  }
  if (!(std::isfinite(residual_tolerance) && residual_tolerance > 0)) {
    return bad("residual_tolerance = " + Fmt(residual_tolerance) + " N; must be finite and > 0");
  }
  if (!(path_residual_tolerance == 0 ||
        (path_residual_tolerance >= residual_tolerance && path_residual_tolerance <= 1e-3))) {
    return bad("path_residual_tolerance = " + Fmt(path_residual_tolerance) +
               " N; must be 0 or in [residual_tolerance, 1e-3] = [" + Fmt(residual_tolerance) +
               ", 0.001]");
  }
  if (max_corrector_iterations < 1) {
    return bad("max_corrector_iterations = " + std::to_string(max_corrector_iterations) +
               "; must be >= 1");
  }
  if (!(max_correction_ratio > 0 && max_correction_ratio <= 10)) {
    return bad("max_correction_ratio = " + Fmt(max_correction_ratio) + "; must be in (0, 10]");
  }
  if (!(std::isfinite(corrector_floor) && corrector_floor >= 0)) {
    return bad("corrector_floor = " + Fmt(corrector_floor) + " m; must be finite and >= 0");
  }
  if (!(std::isfinite(snap_distance) && snap_distance > 0)) {
    return bad("snap_distance = " + Fmt(snap_distance) + " m; must be finite and > 0");
  }
  if (!(tipping_tolerance > 0 && tipping_tolerance <= 0.01)) {
    return bad("tipping_tolerance = " + Fmt(tipping_tolerance) + "; must be in (0, 0.01]");
  }
  if (!std::isfinite(min_node_height)) {
    return bad("min_node_height = " + Fmt(min_node_height) + " m; must be finite");
  }
  return true;
}

namespace {

// The end of a followed ramp, weightless or grounded: the last state reached at fraction
// `lambda`, whether the path completed and was smooth, and the message saying why not.
void FinishRamp(double lambda, const Positions& positions, const Evaluation& evaluation,
                RampResult* result) {
  result->end_fraction = lambda;
  result->end_positions = positions;
  result->end_evaluation = evaluation;
  result->completed = lambda >= 1.0;
  if (!result->completed && result->message.empty()) {
    result->message = "the path stopped at fraction " + Fmt(lambda);
  }
  result->smooth = result->completed && result->snaps.empty();
  if (result->completed && !result->snaps.empty()) {
    const auto& snap = result->snaps.front();
    result->message = "snap-through at fraction " + Fmt(snap.fraction) + " (jump " +
                      Fmt(snap.jump) + " m, score " + Fmt(snap.score_before) + " -> " +
                      Fmt(snap.score_after) + " m)";
  }
}

}  // namespace

namespace {

// An accepted point of a followed ramp (before any snap), kept to warm-start the ramps of nearby
// structures (the robustness samples) at the same λ: the configuration and the inverse of the
// reduced Hessian in the reduced pattern of its tangent space.
struct WarmPoint {
  double lambda = 0;
  RodConfiguration configuration;
  Eigen::MatrixXd inverse;
  std::vector<int> pattern;
  std::vector<char> taut;  // each cable's stretch > 0 there (TautCables)
  // The λ its ramp tried first from here (NaN: none; its next accepted point is the next one).
  double first_try = std::numeric_limits<double>::quiet_NaN();
};

// A state a ramp landed on after a snap (just past its branch's end), offered to the ramps of
// nearby structures as a warm landing (RampShortcuts::landings). No factor: a default-constructed
// Eigen::LLT leaves its status uninitialised, and moving one reads it.
struct LandedState {
  double lambda = 0;
  RodConfiguration configuration;
};

}  // namespace

// The weightless ramp's start corrected at λ = 0, shared by every ramp of a StepChecker (it
// depends only on the structure, the state before the step and the ramp options).
struct RampStartState {
  Linearisation lin;
  int iterations = 0;                // the corrector's
  double margin = kNaN;              // exact stability margin there (MarginFromHessian), N/m
  Eigen::VectorXd margin_vector;     // its eigenvector
  bool has_margin = false;           // margin computed
};

namespace {

// Shortcuts for the ramps of the robustness samples (none: FollowRamp).
struct RampShortcuts {
  // Points of a nearby structure's ramp: at a λ found there the corrector first runs chord
  // iterations with that point's factor from that point's configuration (the first chord step is
  // the first-order change of the equilibrium with the structure), accepted by the same test as
  // the plain corrector's; when they do not contract, the plain corrector runs from the predictor.
  const std::vector<WarmPoint>* warm = nullptr;
  // Receives the accepted points before the first snap (for `warm` of other ramps).
  std::vector<WarmPoint>* record_warm = nullptr;
  // The corrected start (λ = 0) of a ramp of the same structure energy at λ = 0 from the same
  // start (the nominal ramp's, for samples without stiffness and rest-length errors: the force
  // errors scale with λ), taken as this ramp's start instead of correcting it again.
  const Linearisation* start = nullptr;
  // Receives this ramp's corrected start (for `start` of other ramps).
  Linearisation* record_start = nullptr;
  // The start corrected at λ = 0 by CorrectRampStart with this ramp's structure, start and
  // options, and its exact margin: taken instead of correcting it again (it does not depend on
  // the ramp's end actuation), counted in the corrector iterations as when corrected.
  const RampStartState* corrected_start = nullptr;
  // The states a nearby structure's ramp landed on after its snaps (the nominal ramp's): at a
  // branch end the corrector first runs from each of them at λ just past the end, and takes the
  // first that converges to a stable equilibrium farther than snap_distance from the branch end
  // and lower in energy there, instead of the energy-descending solve from the branch end.
  const std::vector<LandedState>* landings = nullptr;
  // Receives this ramp's landed states found by the energy-descending solve (for `landings` of
  // other ramps).
  std::vector<LandedState>* record_landings = nullptr;
  // Once a step across a cable's slack switch (estimated along the predictor) fails, the steps
  // approach that switch (to kTerminalAim distance² short of it) instead of halving towards it
  // or crossing it, until a step across a slack switch is accepted or the branch ends (on the
  // six-strut the samples' branches end where a taut cable goes slack).
  bool approach_terminal_switch = false;
  // The evaluation (score, face, edge) is computed at λ = 1 only (a robustness sample's result
  // needs it nowhere else: its ramp finds no tipping point); the snaps' scores are NaN.
  bool evaluate_end_only = false;
  // After an accepted step off the λ sequence of `warm` (the nominal ramp's, whose warm starts
  // need its dyadic steps), the next step is the accepted one grown by what the cubic rate of its
  // Hermite inconsistency allows (kCubicGrowthSafety (tolerance / error)^(1/3)), between 1 and 2
  // times, instead of doubled when the corrector took at most 3 iterations and kept otherwise.
  bool cubic_step_growth = false;
  // From a point of `warm` whose ramp rejected its first try from there, a step as long as that
  // try or longer is the one that ramp accepted instead (its rejected tries are not made again:
  // on the robust answers of seeds 2 and 3, whose nominal ramps reject their first step, 366 of
  // 404 sample ramps rejected it too).
  bool skip_warm_rejections = false;
  // At a λ without a point of `warm` (or where its chord iterations fail), the chord iterations
  // first run from the predictor with the inverse of the point of `warm` nearest in λ, within this
  // distance, whose cables are taut and slack as at the predictor (E is smooth between slack
  // switches: a factor across one does not contract), before the plain corrector (which
  // factorises at the predictor); 0: none.
  double near_warm_distance = 0;
};

// Steps below min_step, down to this fraction of it, resolve a step whose Hermite consistency
// fails (FollowRampImpl), and the branch end's bisection stops at this width.
constexpr double kSmallestResolvingStep = 1.0 / 4096;
// An accepted step's Hermite inconsistency (FollowRampImpl's `inconsistency`) is at most this
// fraction of snap_distance; a rejected one is halved until the cubic rate puts it at
// kHermiteTarget of that.
constexpr double kHermiteFraction = 0.5;
constexpr double kHermiteTarget = 0.5;
// A step towards a cable's slack switch more than kCrossDistance ahead ends short of it by the
// distance², at most by 1 − this fraction of the distance (FollowRampImpl).
constexpr double kSlackAim = 0.9;
// A step moving the shape more than snap_distance whose end's tangent predicts under this fraction
// of the motion its start's does is halved (FollowRampImpl: a jump to the far branch of a fold
// that the consistency test cannot see).
constexpr double kTangentDrop = 0.25;
// A cable's slack switch nearer than this in λ is crossed by a step with the kink in its middle.
constexpr double kCrossDistance = 0.01;
// RampShortcuts::approach_terminal_switch: a step towards a slack switch `distance` ahead ends
// this many distance² short of it (at least min_step long).
constexpr double kTerminalAim = 2.0;
// RampShortcuts::cubic_step_growth: the growth is this fraction of (tolerance / error)^(1/3).
constexpr double kCubicGrowthSafety = 0.8;
// At most this many of RampShortcuts::landings are tried at one branch end.
constexpr int kMaxWarmLandingTries = 4;
// The Newton steps of the energy-descending landing within which it counts as short (no warm
// landing tried).
constexpr int kShortLandingSteps = 6;

// Whether each cable is taut (length > rest length) at `positions`, into `taut` (resized).
void TautCables(const Structure& structure, const Positions& positions, std::vector<char>* taut) {
  const Eigen::VectorXd lengths = CableLengths(structure, positions);
  taut->resize(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    (*taut)[c] = lengths[c] > structure.cable(c).rest_length;
  }
}

// The first fraction θ of the straight way from shape `a` to shape `b` at which a cable's stretch
// (length − rest length) changes sign, interpolated linearly; kInf when none does. Where one does,
// E is only C¹ and the path has a kink (its tangent jumps).
double FirstSlackSwitch(const Structure& structure, const Positions& a, const Positions& b) {
  double first = kInf;
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const double sa = (a.col(cable.node_b) - a.col(cable.node_a)).norm() - cable.rest_length;
    const double sb = (b.col(cable.node_b) - b.col(cable.node_a)).norm() - cable.rest_length;
    if ((sa > 0) != (sb > 0)) first = std::min(first, sa / (sa - sb));
  }
  return first;
}

// A ramp point's cable lengths: its shortest and longest cable (into `point`, and its
// positions when recorded) and each cable's extremes over the ramp so far (into `result`).
void NoteCableLengths(const Structure& structure, const Positions& positions, double lambda,
                      bool record_positions, RampPoint* point, RampResult* result) {
  const int cables = structure.num_cables();
  if (record_positions) point->positions = positions;
  if (cables == 0) return;
  const Eigen::VectorXd lengths = CableLengths(structure, positions);
  lengths.minCoeff(&point->min_cable);
  lengths.maxCoeff(&point->max_cable);
  point->min_cable_length = lengths[point->min_cable];
  point->max_cable_length = lengths[point->max_cable];
  if (result->cable_min_length.size() == 0) {
    result->cable_min_length = lengths;
    result->cable_max_length = lengths;
    result->cable_min_length_fraction = Eigen::VectorXd::Constant(cables, lambda);
    result->cable_max_length_fraction = Eigen::VectorXd::Constant(cables, lambda);
    return;
  }
  for (int c = 0; c < cables; ++c) {
    if (lengths[c] < result->cable_min_length[c]) {
      result->cable_min_length[c] = lengths[c];
      result->cable_min_length_fraction[c] = lambda;
    }
    if (lengths[c] > result->cable_max_length[c]) {
      result->cable_max_length[c] = lengths[c];
      result->cable_max_length_fraction[c] = lambda;
    }
  }
}

void CopyLinearisation(const Linearisation& from, Linearisation* to) {
  to->configuration = from.configuration;
  to->positions = from.positions;
  to->node_gradient = from.node_gradient;
  to->residual = from.residual;
  to->tangent = std::make_unique<TangentSpace>(*from.tangent);
  to->gradient = from.gradient;
  to->hessian = from.hessian;
  to->llt = from.llt;
  to->positive_definite = from.positive_definite;
}

// The ramp's start corrected at λ = 0 (an energy-descending Newton solve from the start when the
// corrector fails). Returns the corrector iterations, or −1 with result's message and end
// positions set.
int CorrectRampStart(const Structure& structure, const RampSystem& system,
                     const Eigen::VectorXd& start_actuation, const Positions& start_positions,
                     const RampOptions& options, Linearisation* out, RampResult* result) {
  const double tol = options.residual_tolerance;
  const int max_it = options.max_corrector_iterations;
  const RodConfiguration start = RodConfigurationFromPositions(structure, start_positions);
  int used = system.Correct(0.0, start, tol, 4 * max_it, out);
  if (used >= 0) return used;
  const NewtonSolver newton({.residual_tolerance = tol});
  const EquilibriumResult solved =
      newton.Solve(structure, start_actuation, {.start = start_positions});
  if (!solved.converged()) {
    result->message = "the state before the step is not an equilibrium and Newton from it " +
                      std::string(ToString(solved.termination)) + ": " + solved.message;
    result->end_positions = start_positions;
    return -1;
  }
  used = system.Correct(0.0, RodConfigurationFromPositions(structure, solved.positions), tol,
                        max_it, out);
  if (used < 0) {
    result->message = "the state before the step is not a stable equilibrium";
    result->end_positions = solved.positions;
  }
  return used;
}

RampResult FollowRampImpl(const Structure& structure, const Eigen::VectorXd& start_actuation,
                          const Positions& start_positions, const Eigen::VectorXd& actuation,
                          const EvaluationOptions& evaluation, const RampOptions& options,
                          const RampShortcuts& shortcuts) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (!evaluation.IsValid(structure, &why)) throw std::invalid_argument("ramp: " + why);
  ValidateActuation(structure, start_actuation);
  ValidateActuation(structure, actuation);
  CheckPositions(structure, start_positions, "ramp start");
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (options.standing_face >= faces || options.standing_face < -1) {
    throw std::invalid_argument("ramp: standing_face = " + std::to_string(options.standing_face) +
                                "; must be -1 or in [0, " + std::to_string(faces - 1) + "]");
  }
  const RampSystem system(structure, start_actuation, actuation);
  RampResult result;
  const double tol = options.residual_tolerance;
  // (The steps' and the bisection's points before λ = 1.)
  const double path_tol =
      options.path_residual_tolerance > 0 ? options.path_residual_tolerance : tol;
  const int max_it = options.max_corrector_iterations;

  Eigen::VectorXd margin_vector;  // the margin's eigenvector at the previous point
  // The start's exact margin (and margin_vector) from shortcuts.corrected_start.
  double start_margin = kNaN;
  bool have_start_margin = false;
  // (tangent_known: state.tangent is already the tangent at state.lin.)
  auto record = [&](PathState& state, bool tangent_known = false) {
    // (A robustness sample needs the score at its end only.)
    state.evaluation = !shortcuts.evaluate_end_only || state.lambda >= 1
                           ? Evaluate(structure, state.lin.positions, evaluation)
                           : Evaluation{};
    if (!tangent_known) state.tangent = system.Tangent(state.lin);
    RampPoint point;
    point.fraction = state.lambda;
    point.score = state.evaluation.score;
    if (options.compute_margin) {
      // Exact at the start and the end, inverse iteration warm-started in between (the end's
      // eigenvector is not needed: eigenvalues only, the same value).
      if (have_start_margin) {
        point.stability_margin = start_margin;
        have_start_margin = false;
      } else if (state.lambda >= 1.0) {
        point.stability_margin = MarginFromHessian(structure, state.lin.positions,
                                                   *state.lin.tangent, state.lin.hessian);
      } else if (margin_vector.size() == 0) {
        point.stability_margin = MarginFromHessian(
            structure, state.lin.positions, *state.lin.tangent, state.lin.hessian, &margin_vector);
      } else {
        point.stability_margin =
            MarginByInverseIteration(structure, state.lin.positions, *state.lin.tangent,
                                     state.lin.hessian, state.lin.llt, &margin_vector);
      }
      if (std::isnan(result.min_stability_margin) ||
          !(point.stability_margin >= result.min_stability_margin)) {
        result.min_stability_margin = point.stability_margin;
        result.min_margin_fraction = state.lambda;
      }
    }
    if (structure.num_rods() > 1) {
      point.rod_gap = MinimumRodClearance(structure, state.lin.positions).gap;
      if (std::isnan(result.min_rod_gap) || point.rod_gap < result.min_rod_gap) {
        result.min_rod_gap = point.rod_gap;
        result.min_rod_gap_fraction = state.lambda;
      }
    }
    if (options.standing_face >= 0) {
      point.min_node_height = CheckStanding(structure, state.lin.positions, options.standing_face,
                                            options.min_node_height)
                                  .min_node_height;
      if (std::isnan(result.min_node_height) || point.min_node_height < result.min_node_height) {
        result.min_node_height = point.min_node_height;
        result.min_node_height_fraction = state.lambda;
      }
    }
    NoteCableLengths(structure, state.lin.positions, state.lambda, options.record_points, &point,
                     &result);
    if (options.record_points) result.points.push_back(point);
  };

  // The start, corrected at λ = 0 (an energy-descending Newton solve when the corrector fails).
  PathState current;
  if (shortcuts.start) {
    CopyLinearisation(*shortcuts.start, &current.lin);
    current.lambda = 0;
    record(current);
  } else {
    int used = 0;
    if (shortcuts.corrected_start) {
      CopyLinearisation(shortcuts.corrected_start->lin, &current.lin);
      used = shortcuts.corrected_start->iterations;
      if (options.compute_margin && shortcuts.corrected_start->has_margin) {
        start_margin = shortcuts.corrected_start->margin;
        margin_vector = shortcuts.corrected_start->margin_vector;
        have_start_margin = true;
      }
    } else {
      used = CorrectRampStart(structure, system, start_actuation, start_positions, options,
                              &current.lin, &result);
      if (used < 0) return result;
    }
    result.corrector_iterations += used;
    current.lambda = 0;
    record(current);
    if (shortcuts.record_start) CopyLinearisation(current.lin, shortcuts.record_start);
  }
  auto keep_warm = [&](const PathState& state) {
    if (!shortcuts.record_warm || !result.snaps.empty() || !state.lin.positive_definite) return;
    WarmPoint point{.lambda = state.lambda,
                    .configuration = state.lin.configuration,
                    .inverse = state.lin.llt.solve(
                        Eigen::MatrixXd::Identity(state.lin.hessian.rows(), state.lin.hessian.cols())),
                    .pattern = state.lin.tangent->reduced_index(),
                    .taut = {}};
    TautCables(structure, state.lin.positions, &point.taut);
    shortcuts.record_warm->push_back(std::move(point));
  };
  // The nominal ramp's point at this λ, if any (where this path keeps the nominal one's step
  // sequence, rejected steps included; a warm start is only a start: its point is accepted by the
  // same tests, the consistency with the branch included).
  auto warm_at = [&](double lambda) -> const WarmPoint* {
    if (!shortcuts.warm) return nullptr;
    for (const WarmPoint& w : *shortcuts.warm) {
      if (w.lambda == lambda) return &w;
    }
    return nullptr;
  };
  keep_warm(current);

  auto note_crossing = [&](const PathState& before, PathState& after, bool by_snap,
                           double snap_fraction) {
    if (!std::isnan(result.tipping_fraction) || !options.find_tipping) return;
    if (!(after.evaluation.score <= 0)) return;
    if (before.lambda == 0 && before.evaluation.score <= 0 && &before == &after) {
      result.tipping_fraction = 0;
      result.tipping_slope = ScoreSlope(structure, after);
      result.tipping_positions = after.lin.positions;
      return;
    }
    if (!(before.evaluation.score > 0)) return;
    if (by_snap) {
      result.tipping_fraction = snap_fraction;
      result.tipping_by_snap = true;
      result.tipping_positions = after.lin.positions;
      return;
    }
    // Newton on the score in λ (its slope from the path's tangent), started at the root of the
    // cubic Hermite interpolant of the two points' scores and slopes, safeguarded by bisection
    // inside the bracket; each value is a predictor from the nearer end and a corrector.
    double a = before.lambda, b = after.lambda;
    const double fa0 = before.evaluation.score, fb0 = after.evaluation.score;
    const double width = b - a;
    const double da = ScoreSlope(structure, before) * width,
                 db = ScoreSlope(structure, after) * width;
    double x = a + width * fa0 / (fa0 - fb0);  // secant, the fallback
    if (std::isfinite(da) && std::isfinite(db)) {
      // Hermite on t in [0, 1]: p(t) = h00 fa + h10 da + h01 fb + h11 db; bisect it (cheap).
      auto hermite = [&](double t) {
        const double t2 = t * t, t3 = t2 * t;
        return (2 * t3 - 3 * t2 + 1) * fa0 + (t3 - 2 * t2 + t) * da + (-2 * t3 + 3 * t2) * fb0 +
               (t3 - t2) * db;
      };
      double lo = 0, hi = 1;
      for (int k = 0; k < 40; ++k) {
        const double mid = 0.5 * (lo + hi);
        (hermite(mid) > 0 ? lo : hi) = mid;
      }
      x = a + width * 0.5 * (lo + hi);
    }
    PathState probe;
    bool have_probe = false;
    for (int k = 0; k < 30; ++k) {
      if (!(x > a && x < b)) x = 0.5 * (a + b);
      const PathState& base = x - before.lambda <= after.lambda - x ? before : after;
      const RodConfiguration predicted = system.Predict(base.lin, base.tangent, x - base.lambda);
      const int used = system.Correct(x, predicted, tol, max_it, &probe.lin);
      if (used < 0) break;
      result.corrector_iterations += used;
      probe.lambda = x;
      probe.evaluation = Evaluate(structure, probe.lin.positions, evaluation);
      probe.tangent = system.Tangent(probe.lin);
      have_probe = true;
      result.tipping_positions = probe.lin.positions;
      result.tipping_point_fraction = x;
      result.tipping_face = probe.evaluation.face;
      result.tipping_edge = probe.evaluation.edge;
      const double fx = probe.evaluation.score;
      (fx > 0 ? a : b) = x;
      const double slope = ScoreSlope(structure, probe);
      const double next = x - fx / slope;
      if (std::abs(next - x) <= options.tipping_tolerance || b - a <= options.tipping_tolerance) {
        x = std::clamp(next, a, b);
        break;
      }
      x = (std::isfinite(next) && next > a && next < b) ? next : 0.5 * (a + b);
    }
    result.tipping_fraction = x;
    result.tipping_slope = have_probe ? ScoreSlope(structure, probe) : ScoreSlope(structure, after);
    result.tipping_positions = have_probe ? probe.lin.positions : after.lin.positions;
  };
  if (current.evaluation.score <= 0) note_crossing(current, current, false, 0);

  // The Hermite (trapezoid) consistency of two linearised points a and b (with their tangents) as
  // points of one smooth branch: the shapes predicted from each to the middle λ (a forward, b
  // backward) differ by O(h³) on a smooth branch (the retraction's second-order terms cancel to
  // that order), by O(h |Δx'|) across a cable's slack switch (E is C¹ there), and by about the
  // jump when b lies on another branch (a corrector that landed past a fold). Largest node
  // distance, rigid motions aside (the two points' gauges may pin other coordinates), m.
  const double hermite_tolerance = kHermiteFraction * options.snap_distance;
  const double smallest_step = kSmallestResolvingStep * options.min_step;
  auto inconsistency = [&](const PathState& a, const PathState& b) {
    const double half = 0.5 * (b.lambda - a.lambda);
    const Positions from_a = NodePositions(structure, system.Predict(a.lin, a.tangent, half));
    const Positions from_b = NodePositions(structure, system.Predict(b.lin, b.tangent, -half));
    const double plain = LargestNodeMove(from_a, from_b);
    if (plain <= hermite_tolerance) return plain;
    return std::min(plain, AlignedMaxDistance(from_a, from_b));
  };
  // The step after a rejected one whose inconsistency was e: halved as often as the cubic rate
  // needs to bring e to kHermiteTarget of the tolerance (at least once; halvings, not the rate's
  // step itself, so that nearby ramps keep the same λ sequence, the robustness samples' warm
  // starts).
  auto hermite_shortened = [&](double step, double e) {
    double shorter = 0.5 * step;
    while (shorter > smallest_step &&
           e * std::pow(shorter / step, 3) > kHermiteTarget * hermite_tolerance) {
      shorter *= 0.5;
    }
    return std::max(shorter, smallest_step);
  };

  // Whether b's tangent predicts much less motion over the step than a's (under kTangentDrop of
  // it) while the shape moved more than snap_distance: the one data set the consistency test
  // cannot tell from a smooth branch. Near a fold the tangent grows without bound along the
  // critical mode, which is also the direction of the jump, so a corrector that landed on the far
  // branch D away (its tangent small there) with (h/2) |t_a| ≈ D passes it. On the steps of the
  // built-in steps and seed4.json (9,448 steps moving over 1 mm) the ratio was never under 0.5.
  // `predicted`: the predictor from a at b's λ.
  // (The rigid alignment, an SVD, last: it decides only when the tangents' test holds.)
  auto turned_away = [&](const PathState& a, const PathState& b, const Positions& predicted) {
    if (!(LargestNodeMove(b.lin.positions, a.lin.positions) > options.snap_distance)) return false;
    const double forward = LargestNodeMove(predicted, a.lin.positions);
    const double backward = LargestNodeMove(
        NodePositions(structure, system.Predict(b.lin, b.tangent, a.lambda - b.lambda)),
        b.lin.positions);
    if (backward >= kTangentDrop * forward) return false;
    return AlignedMaxDistance(b.lin.positions, a.lin.positions) > options.snap_distance;
  };
  // The step towards a cable's slack switch `distance` ahead in λ (its estimate along the
  // predictor, off by about 0.15 distance² on the built-in steps), kInf when there is none. The
  // consistency error of a step across a kink at δ from its middle is about δ |Δx'| (plus
  // O(h²)), so a near switch (within kCrossDistance) is crossed by a step twice as long, the kink
  // in its middle (at least kSmallestResolvingStep min_step: a cable at its rest length along
  // the path does not stall it); a farther one is approached to just short of it (by distance², at
  // most 1 − kSlackAim of the way), to estimate it again from there.
  auto slack_aimed = [&](double distance) {
    if (!(distance < kInf)) return kInf;
    if (distance <= kCrossDistance) return std::max(2 * distance, smallest_step);
    return distance - std::min((1 - kSlackAim) * distance, distance * distance);
  };

  // The plain corrector's acceptance: the corrected point near the point predicted from the
  // current one (`predicted`: its node positions).
  auto near_predicted = [&](const Linearisation& corrected, const Positions& predicted) {
    const double predicted_move = LargestNodeMove(predicted, current.lin.positions);
    const double allowed = options.max_correction_ratio * predicted_move + options.corrector_floor;
    // The corrector's gauge may pin another coordinate than the predictor's (the spin pin goes
    // to whichever rod the spin moves most): compare shapes, rigid motions aside.
    return LargestNodeMove(corrected.positions, predicted) <= allowed ||
           AlignedMaxDistance(corrected.positions, predicted) <= allowed;
  };

  double h = std::min(options.initial_step, options.max_step);
  // RampShortcuts::skip_warm_rejections: the step from the current point, h, shortened to the
  // accepted one of `warm`'s ramp where that ramp rejected a try at least as long from here.
  auto skip_warm_rejections = [&] {
    if (!shortcuts.skip_warm_rejections) return;
    const WarmPoint* here = warm_at(current.lambda);
    if (!here || here + 1 == shortcuts.warm->data() + shortcuts.warm->size()) return;
    const double next = (here + 1)->lambda;  // its ramp's next accepted point
    if (next < here->first_try && current.lambda + h >= here->first_try) {
      h = next - current.lambda;
    }
  };
  skip_warm_rejections();
  // The nearest point of `warm` to λ other than at λ itself, within near_warm_distance, whose
  // cables are taut and slack as `taut` says (RampShortcuts::near_warm_distance); null if none.
  auto near_warm = [&](double lambda, const std::vector<char>& taut) -> const WarmPoint* {
    if (!shortcuts.warm || !(shortcuts.near_warm_distance > 0)) return nullptr;
    const WarmPoint* nearest = nullptr;
    for (const WarmPoint& w : *shortcuts.warm) {
      const double distance = std::abs(w.lambda - lambda);
      if (w.lambda == lambda || distance > shortcuts.near_warm_distance || w.taut != taut) continue;
      if (!nearest || distance < std::abs(nearest->lambda - lambda)) nearest = &w;
    }
    return nearest;
  };
  std::vector<char> predicted_taut;  // scratch of near_warm's callers
  // RampShortcuts::approach_terminal_switch: a step across a slack switch failed on this branch.
  bool terminal = false;
  double terminal_h = 0;  // the step that failed across it
  constexpr int kMaxSteps = 100000;
  PathState trial;
  for (int guard = 0; current.lambda < 1 && guard < kMaxSteps; ++guard) {
    double step = std::min(h, 1.0 - current.lambda);
    bool to_end = 1.0 - current.lambda <= h;
    RodConfiguration predicted = system.Predict(current.lin, current.tangent, step);
    Positions predicted_positions = NodePositions(structure, predicted);
    // A cable's slack switch ahead (along the predictor): the kink is approached and crossed by
    // the steps of slack_aimed, so that the step across it passes the consistency test without a
    // cascade of halvings (a shortened step does not double the step size).
    const double switch_at =
        FirstSlackSwitch(structure, current.lin.positions, predicted_positions) * step;
    bool aimed = false;
    double aim = slack_aimed(switch_at);
    if (terminal && switch_at < step) {
      // (A branch that seems to end at a slack switch: approached, not crossed.)
      const double approach =
          std::max(options.min_step, switch_at - kTerminalAim * switch_at * switch_at);
      if (approach < step) aim = approach;
    }
    if (aim < step) {
      aimed = true;
      step = aim;
      to_end = false;
      predicted = system.Predict(current.lin, current.tangent, step);
      predicted_positions = NodePositions(structure, predicted);
    }
    const double lambda = to_end ? 1.0 : current.lambda + step;
    const double step_tol = lambda >= 1 ? tol : path_tol;
    if (shortcuts.record_warm && !shortcuts.record_warm->empty() &&
        shortcuts.record_warm->back().lambda == current.lambda &&
        std::isnan(shortcuts.record_warm->back().first_try)) {
      shortcuts.record_warm->back().first_try = lambda;
    }
    int used = -1;
    bool accepted = false;
    if (const WarmPoint* warm = warm_at(lambda)) {
      used = system.CorrectWithInverse(lambda, warm->configuration, warm->inverse, warm->pattern,
                                      step_tol, max_it, &trial.lin);
      accepted = used >= 0 && near_predicted(trial.lin, predicted_positions);
    }
    if (!accepted && shortcuts.near_warm_distance > 0) {
      TautCables(structure, predicted_positions, &predicted_taut);
      if (const WarmPoint* warm = near_warm(lambda, predicted_taut)) {
        used = system.CorrectWithInverse(lambda, predicted, warm->inverse, warm->pattern, step_tol,
                                        max_it, &trial.lin);
        accepted = used >= 0 && near_predicted(trial.lin, predicted_positions);
      }
    }
    if (!accepted) {
      used = system.Correct(lambda, predicted, step_tol, max_it, &trial.lin);
      accepted = used >= 0 && near_predicted(trial.lin, predicted_positions);
    }
    // The step must be consistent with one smooth branch (inconsistency): else the corrector may
    // have landed past a fold on another branch (a steep predictor moves far, and so may the
    // corrector), so it is shortened like a rejected step, below min_step too (the corrector
    // converged: the path is there, only steep or kinked); then no jump hides in an accepted step
    // and the branch end is found whatever the step sequence.
    double error = 0;
    if (accepted) {
      trial.lambda = lambda;
      trial.tangent = system.Tangent(trial.lin);
      error = inconsistency(current, trial);
      // (And the one jump that test cannot see, turned_away: halved.)
      const bool turned =
          error <= hermite_tolerance && turned_away(current, trial, predicted_positions);
      if ((turned || !(error <= hermite_tolerance)) && step > smallest_step) {
        ++result.rejected_steps;
        if (turned) {
          h = std::max(smallest_step, 0.5 * step);
          continue;
        }
        // A kink (a slack switch between the two points, estimated from the corrected point,
        // better than from the predictor) in the first part of the step is put in the middle of
        // the next; one in the second part, where a centred crossing was too long, is approached
        // to an eighth of its distance, to be crossed from there by a step four times shorter.
        // Without one the step is shortened at the cubic rate.
        const double theta =
            FirstSlackSwitch(structure, current.lin.positions, trial.lin.positions);
        if (theta < kInf) {
          h = std::max(smallest_step, std::min(0.9 * step, theta < 0.45 ? 2 * theta * step
                                                                        : 0.875 * theta * step));
        } else {
          h = hermite_shortened(step, error);
        }
        continue;
      }
    }
    if (accepted) {
      // (A step across a slack switch accepted: the branch goes on; the step size from before.)
      const bool crossed =
          terminal &&
          FirstSlackSwitch(structure, current.lin.positions, trial.lin.positions) < kInf;
      result.corrector_iterations += used;
      ++result.steps;
      record(trial, /*tangent_known=*/true);
      note_crossing(current, trial, false, 0);
      std::swap(current, trial);
      keep_warm(current);
      if (shortcuts.cubic_step_growth && !aimed && !warm_at(current.lambda)) {
        // (Off the nominal ramp's λ sequence: grown by what the cubic rate of the inconsistency
        // allows, whatever the corrector's iterations, up to twice.)
        const double rate = error > 0 ? kCubicGrowthSafety * std::cbrt(hermite_tolerance / error)
                                      : 2.0;
        h = std::min(options.max_step, step * std::clamp(rate, 1.0, 2.0));
      } else {
        if (used <= 3 && !aimed) h = std::min(2 * h, options.max_step);
        // (A doubled step whose inconsistency the cubic rate puts over the tolerance is not.)
        if (!aimed && h > step && error * std::pow(h / step, 3) > hermite_tolerance) h = step;
      }
      if (crossed) {
        terminal = false;
        h = std::max(h, std::min(0.5 * terminal_h, options.max_step));
      }
      skip_warm_rejections();
      continue;
    }
    ++result.rejected_steps;
    if (step > options.min_step) {
      h = std::max(0.5 * step, options.min_step);
      if (shortcuts.approach_terminal_switch && switch_at < step && !(terminal && aimed)) {
        // The step across a slack switch failed: the branch may end there; approach it.
        terminal = true;
        terminal_h = step;
        const double approach = switch_at - kTerminalAim * switch_at * switch_at;
        if (approach >= options.min_step) h = approach;
      }
      continue;
    }
    // The branch ends within min_step: let the robot settle where an energy-descending solve from
    // the last state lands, just past the end.
    const double past = std::min(1.0, current.lambda + 2 * options.min_step);
    PathState landed;
    int used_landing = -1;
    const int warm_landings_before = result.warm_landings;
    // Only where the descent from the branch end is long: it is first run with a budget of
    // kShortLandingSteps Newton steps (when it converges within them its result is the plain
    // ramp's, bit for bit); the candidates are tried only when it did not converge (a long descent,
    // the snaps of far landings), else a near landing (a smooth continuation across a cable's
    // slack point) could be replaced by a far candidate that also converges and lies lower.
    // The energy-descending landing: Newton from the branch end's state at `past` within
    // `max_newton` steps (its stability is not needed: the corrector linearises the landed
    // state), then the corrector from where it settled; both's iterations, or −1.
    auto descend_to = [&](const PathState& from, double at, int max_newton, bool* converged,
                          PathState* out) {
      const NewtonSolver newton({.residual_tolerance = tol,
                                 .max_iterations = max_newton,
                                 .compute_stability = false});
      const EquilibriumResult settled =
          newton.Solve(structure, system.Actuation(at), {.start = from.lin.positions});
      *converged = settled.converged();
      if (!settled.converged()) return -1;
      const int used = system.Correct(
          at, RodConfigurationFromPositions(structure, settled.positions), tol, max_it, &out->lin);
      return used >= 0 ? used + settled.iterations : -1;
    };
    auto descend = [&](int max_newton, bool* converged) {
      return descend_to(current, past, max_newton, converged, &landed);
    };
    bool must_leave = false;
    bool short_converged = false;
    if (shortcuts.landings) {
      used_landing = descend(kShortLandingSteps, &short_converged);
      must_leave = !short_converged;
    }
    if (must_leave) {
      const Eigen::VectorXd past_actuation = system.Actuation(past);
      Positions gradient_scratch;
      const double end_energy =
          EnergyAndNodeGradient(structure, past_actuation, current.lin.positions, &gradient_scratch);
      int tries = 0;
      for (const LandedState& w : *shortcuts.landings) {
        if (++tries > kMaxWarmLandingTries) break;
        // (As many iterations as the ramp's start gets: the landed state is a λ-step away.)
        const int used = system.Correct(past, w.configuration, tol, 4 * max_it, &landed.lin);
        if (used < 0) continue;
        if (!(AlignedMaxDistance(current.lin.positions, landed.lin.positions) >
              options.snap_distance)) {
          continue;
        }
        if (!(EnergyAndNodeGradient(structure, past_actuation, landed.lin.positions,
                                    &gradient_scratch) < end_energy)) {
          continue;
        }
        used_landing = used;
        ++result.warm_landings;
        break;
      }
    }
    if (used_landing < 0 && !short_converged) {
      bool converged = false;
      used_landing = descend(NewtonSolverOptions{}.max_iterations, &converged);
    }
    if (used_landing < 0) {
      result.message = "the path ends at fraction " + Fmt(current.lambda) +
                       " and no stable equilibrium was found just past it";
      break;
    }
    if (shortcuts.record_landings && result.warm_landings == warm_landings_before) {
      shortcuts.record_landings->push_back(
          {.lambda = past, .configuration = landed.lin.configuration});
    }
    result.corrector_iterations += used_landing;
    landed.lambda = past;
    double jump = AlignedMaxDistance(current.lin.positions, landed.lin.positions);
    if (jump > options.snap_distance) {
      // A fold, or a steep but continuous path (a soft mode after a cable went slack moves the
      // shape some mm per min_step)? A landing consistent with the branch end as a point of one
      // smooth branch is continuous. Else the branch's end is located by bisection in λ, with
      // the steps' corrector and tests from the last point of the path (each point it accepts is
      // one), and the robot lands again just past that: a fold's jump stays finite there however
      // fine the bisection (D + c√h), a continuous path's does not (the landing is then within
      // snap_distance and followed on).
      landed.tangent = system.Tangent(landed.lin);
      if (inconsistency(current, landed) <= hermite_tolerance &&
          !turned_away(current, landed,
                       NodePositions(structure, system.Predict(current.lin, current.tangent,
                                                               past - current.lambda)))) {
        jump = 0;
        ++result.continued_branch_ends;
      } else {
        // The corrector from the path failed at `beyond` (the rejected step's end). The
        // bisection stops where the path's predicted move to `beyond` is under half of
        // snap_distance: a continuous path moves at most about twice its first-order prediction
        // there (the √ of a fold's approach), so a landing there within snap_distance is then the
        // path's, one farther a jump; when that holds for `past` from the start, the landing
        // there already tells, and none is made again. The prediction is the branch end's
        // tangent's, and where a cable's slack switch lies between the branch end and the
        // landing (the path's rate may jump there) the larger of it and the landing's tangent's.
        // Else the bisection goes down to kSmallestResolvingStep min_step.
        double beyond = std::min(past, current.lambda + step);
        const bool kinked =
            FirstSlackSwitch(structure, current.lin.positions, landed.lin.positions) < kInf;
        auto predicted_move = [&](double distance) {
          const double ahead = LargestNodeMove(
              NodePositions(structure, system.Predict(current.lin, current.tangent, distance)),
              current.lin.positions);
          if (!kinked) return ahead;
          return std::max(ahead, LargestNodeMove(NodePositions(structure,
                                                               system.Predict(landed.lin,
                                                                              landed.tangent,
                                                                              -distance)),
                                                 landed.lin.positions));
        };
        const bool landing_tells =
            predicted_move(past - current.lambda) <= 0.5 * options.snap_distance;
        bool no_landing = false;
        // A jump under twice snap_distance is decided where the end is located down to
        // kSmallestResolvingStep min_step and the landing made 2 kSmallestResolvingStep min_step
        // on (a second pass; D + c√h: there the landing's distance matters).
        for (bool full : {false, true}) {
          bool bisected = false;
          while (beyond - current.lambda > smallest_step &&
                 (full || predicted_move(beyond - current.lambda) > 0.5 * options.snap_distance)) {
            bisected = true;
            const double mid = 0.5 * (current.lambda + beyond);
            const RodConfiguration guess =
                system.Predict(current.lin, current.tangent, mid - current.lambda);
            const Positions guess_positions = NodePositions(structure, guess);
            const int used_mid = system.Correct(mid, guess, path_tol, max_it, &trial.lin);
            bool on_path = false;
            if (used_mid >= 0) {
              if (near_predicted(trial.lin, guess_positions)) {
                trial.lambda = mid;
                trial.tangent = system.Tangent(trial.lin);
                on_path = inconsistency(current, trial) <= hermite_tolerance &&
                          !turned_away(current, trial, guess_positions);
              }
            }
            if (!on_path) {
              beyond = mid;
              continue;
            }
            result.corrector_iterations += used_mid;
            ++result.steps;
            record(trial, /*tangent_known=*/true);
            note_crossing(current, trial, false, 0);
            std::swap(current, trial);
            keep_warm(current);
          }
          // Land just past the located end (at `beyond`, at least 2 kSmallestResolvingStep
          // min_step on): a descent of kShortLandingSteps Newton steps from it, else the corrector
          // from the landing at `past` (when it converges to a stable equilibrium farther than
          // snap_distance and lower in energy: the same far branch), else the full descent.
          if (bisected || full || !landing_tells) {
            const double distance =
                full ? 2 * smallest_step : std::max(2 * smallest_step, beyond - current.lambda);
            const double at = std::min(1.0, current.lambda + distance);
            PathState again;
            bool converged = false;
            int used_again = descend_to(current, at, kShortLandingSteps, &converged, &again);
            if (used_again < 0 && !converged) {
              const int used =
                  system.Correct(at, landed.lin.configuration, tol, max_it, &again.lin);
              if (used >= 0 &&
                  AlignedMaxDistance(current.lin.positions, again.lin.positions) >
                      options.snap_distance) {
                Positions gradient_scratch;
                const Eigen::VectorXd at_actuation = system.Actuation(at);
                if (EnergyAndNodeGradient(structure, at_actuation, again.lin.positions,
                                          &gradient_scratch) <
                    EnergyAndNodeGradient(structure, at_actuation, current.lin.positions,
                                          &gradient_scratch)) {
                  used_again = used;
                }
              }
              if (used_again < 0) {
                used_again = descend_to(current, at, NewtonSolverOptions{}.max_iterations,
                                        &converged, &again);
              }
            }
            if (used_again < 0) {
              no_landing = true;
              break;
            }
            result.corrector_iterations += used_again;
            again.lambda = at;
            std::swap(landed, again);
            jump = AlignedMaxDistance(current.lin.positions, landed.lin.positions);
            if (!(jump > options.snap_distance)) ++result.continued_branch_ends;
          }
          if (full || !(jump > options.snap_distance) || jump > 2 * options.snap_distance) break;
        }
        if (no_landing) {
          result.message = "the path ends at fraction " + Fmt(current.lambda) +
                           " and no stable equilibrium was found just past it";
          break;
        }
      }
    }
    record(landed);
    if (jump > options.snap_distance) {
      RampSnap snap{.fraction = current.lambda,
                    .jump = jump,
                    .score_before = current.evaluation.score,
                    .score_after = landed.evaluation.score};
      result.snaps.push_back(snap);
      if (std::isnan(result.fold_fraction)) result.fold_fraction = current.lambda;
      result.max_jump = std::max(result.max_jump, jump);
      note_crossing(current, landed, true, current.lambda);
    } else {
      note_crossing(current, landed, false, 0);
    }
    ++result.steps;
    std::swap(current, landed);
    terminal = false;
    h = std::max(options.min_step, std::min(options.initial_step, options.max_step) / 16);
  }

  FinishRamp(current.lambda, current.lin.positions, current.evaluation, &result);
  return result;
}

}  // namespace

RampResult FollowRamp(const Structure& structure, const Eigen::VectorXd& start_actuation,
                      const Positions& start_positions, const Eigen::VectorXd& actuation,
                      const EvaluationOptions& evaluation, const RampOptions& options) {
  return FollowRampImpl(structure, start_actuation, start_positions, actuation, evaluation, options,
                        {});
}

// ---- The ramp on the ground ---------------------------------------------------------------------

RampResult FollowGroundedRamp(const Structure& structure, const Eigen::VectorXd& start_actuation,
                              const Positions& start_positions, const Eigen::VectorXd& actuation,
                              const std::array<int, 3>& support_nodes, GroundContact contact,
                              const EvaluationOptions& evaluation, const RampOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (!evaluation.IsValid(structure, &why)) throw std::invalid_argument("ramp: " + why);
  ValidateActuation(structure, start_actuation);
  ValidateActuation(structure, actuation);
  CheckPositions(structure, start_positions, "ramp start");
  const int faces = static_cast<int>(structure.closed_faces().size());
  if (options.standing_face >= faces || options.standing_face < -1) {
    throw std::invalid_argument("ramp: standing_face = " + std::to_string(options.standing_face) +
                                "; must be -1 or in [0, " + std::to_string(faces - 1) + "]");
  }
  GroundedStaticsOptions solver_options;
  solver_options.support_nodes = support_nodes;
  solver_options.contact = contact;
  solver_options.residual_tolerance = options.residual_tolerance;
  solver_options.max_iterations = std::max(50, 4 * options.max_corrector_iterations);
  if (!solver_options.IsValid(structure, &why)) throw std::invalid_argument("ramp: " + why);
  const GroundedNewtonSolver solver(solver_options);
  const Eigen::VectorXd delta = actuation - start_actuation;

  struct Point {
    double lambda = 0;
    Positions positions;
    Evaluation evaluation;
  };
  RampResult result;
  // A stable grounded equilibrium at λ from `from`; false when none was found.
  auto solve = [&](double lambda, const Positions& from, Point* out) {
    SolveOptions solve_options;
    solve_options.start = from;
    const EquilibriumResult r =
        solver.Solve(structure, start_actuation + lambda * delta, solve_options);
    result.corrector_iterations += r.iterations;
    if (!r.converged() || r.stability != Stability::kStable) return false;
    out->lambda = lambda;
    out->positions = r.positions;
    out->evaluation = Evaluate(structure, r.positions, evaluation);
    return true;
  };
  auto record = [&](const Point& point) {
    RampPoint p;
    p.fraction = point.lambda;
    p.score = point.evaluation.score;
    if (options.compute_margin) {
      p.stability_margin =
          GroundedStabilityMargin(structure, start_actuation + point.lambda * delta, point.positions,
                                  support_nodes, contact);
      if (std::isnan(result.min_stability_margin) ||
          !(p.stability_margin >= result.min_stability_margin)) {
        result.min_stability_margin = p.stability_margin;
        result.min_margin_fraction = point.lambda;
      }
    }
    if (structure.num_rods() > 1) {
      p.rod_gap = MinimumRodClearance(structure, point.positions).gap;
      if (std::isnan(result.min_rod_gap) || p.rod_gap < result.min_rod_gap) {
        result.min_rod_gap = p.rod_gap;
        result.min_rod_gap_fraction = point.lambda;
      }
    }
    if (options.standing_face >= 0) {
      p.min_node_height =
          CheckStanding(structure, point.positions, options.standing_face, options.min_node_height)
              .min_node_height;
      if (std::isnan(result.min_node_height) || p.min_node_height < result.min_node_height) {
        result.min_node_height = p.min_node_height;
        result.min_node_height_fraction = point.lambda;
      }
    }
    NoteCableLengths(structure, point.positions, point.lambda, options.record_points, &p, &result);
    if (options.record_points) result.points.push_back(p);
  };
  // The tipping point between `before` (score > 0) and `after` (score <= 0): Illinois false
  // position on λ, each value solved from the nearer end.
  auto note_crossing = [&](const Point& before, const Point& after, bool by_snap) {
    if (!std::isnan(result.tipping_fraction) || !options.find_tipping) return;
    if (!(after.evaluation.score <= 0)) return;
    if (&before == &after) {
      result.tipping_fraction = after.lambda;
      return;
    }
    if (!(before.evaluation.score > 0)) return;
    if (by_snap) {
      result.tipping_fraction = before.lambda;
      result.tipping_by_snap = true;
      return;
    }
    Point lo = before, hi = after;
    int side = 0;
    double f_lo = lo.evaluation.score, f_hi = hi.evaluation.score;
    for (int k = 0; k < 60 && hi.lambda - lo.lambda > options.tipping_tolerance; ++k) {
      double x = (lo.lambda * f_hi - hi.lambda * f_lo) / (f_hi - f_lo);
      if (!(x > lo.lambda && x < hi.lambda)) x = 0.5 * (lo.lambda + hi.lambda);
      Point probe;
      if (!solve(x, (x - lo.lambda <= hi.lambda - x ? lo : hi).positions, &probe)) break;
      if (probe.evaluation.score > 0) {
        lo = probe;
        f_lo = probe.evaluation.score;
        if (side == -1) f_hi *= 0.5;
        side = -1;
      } else {
        hi = probe;
        f_hi = probe.evaluation.score;
        if (side == 1) f_lo *= 0.5;
        side = 1;
      }
    }
    result.tipping_fraction = hi.lambda;
    result.tipping_slope = (hi.evaluation.score - lo.evaluation.score) /
                           std::max(hi.lambda - lo.lambda, std::numeric_limits<double>::min());
    result.tipping_positions = hi.positions;
  };

  // The tangent dx/dλ at an accepted point (ground frame, m per unit λ): the implicit-function
  // tangent of the grounded statics (GroundedSensitivity::PositionDerivative along F − F_start,
  // from the null-space Hessian Zᵀ H_L Z); false where that Hessian is singular (a fold).
  auto tangent = [&](const Point& point, Positions* out) {
    const GroundedSensitivity sensitivity(structure, start_actuation + point.lambda * delta,
                                          point.positions, support_nodes, contact);
    if (!sensitivity.nonsingular()) return false;
    *out = sensitivity.PositionDerivative(delta);
    return out->allFinite();
  };
  auto largest_node_norm = [](const Positions& t) { return t.colwise().norm().maxCoeff(); };
  // The step-sequence-independent snap test (the file comment; FollowRamp's): a step from `a` to
  // `b` is consistent with one smooth branch when the shapes predicted from both ends along their
  // tangents to the middle λ agree within snap_distance / 2 (the trapezoid rule: O(h³) on a
  // smooth branch, about the jump when the corrector landed on another branch), and, when it moved
  // more than snap_distance, b's tangent predicts at least a quarter of the motion a's does (the
  // fold's approach, where the tangent grows along the jump's direction).
  const double hermite_tolerance = kHermiteFraction * options.snap_distance;
  double last_mismatch = 0;  // of the last step tested
  auto consistent = [&](const Point& a, const Positions& ta, const Point& b, const Positions& tb,
                        double move) {
    const double half = 0.5 * (b.lambda - a.lambda);
    const double mismatch =
        AlignedMaxDistance(a.positions + half * ta, b.positions - half * tb);
    last_mismatch = mismatch;
    if (!(mismatch <= hermite_tolerance)) return false;
    if (move > options.snap_distance &&
        largest_node_norm(tb) < kTangentDrop * largest_node_norm(ta)) {
      return false;
    }
    return true;
  };

  Point current;
  if (!solve(0.0, start_positions, &current)) {
    result.message = "the state before the step has no stable grounded equilibrium near the start";
    result.end_positions = start_positions;
    return result;
  }
  record(current);
  note_crossing(current, current, false);
  // A state folded through the ground plane (the CoM or a node under it, the structure hanging
  // from its support nodes: GroundReactions::below_ground) is outside what the grounded model
  // describes, and there its equilibria are not followed smoothly: grounded solves 1e-6 apart in λ
  // from the same point land up to a metre apart (forward and backward differences disagree by
  // 1e6 m per unit λ on the fold steps of the tests), so no tangent test means anything there. The
  // ramp reaches such states only past a snap (the fall through the ground is one, found by the
  // test above); from them it carries the state on to λ = 1 with main's test: a step is accepted
  // when its move is within the last step's rate (× 2 max_correction_ratio, + corrector_floor; the
  // first rate from a probe at min_step), and a branch end's landing is 2 min_step past it.
  auto below_ground = [&](const Point& point) {
    const Eigen::Vector3d down = DownDirection(structure, point.positions, support_nodes);
    const Eigen::Vector3d anchor = point.positions.col(support_nodes[0]);
    if (!(-down.dot(CenterOfMass(structure, point.positions) - anchor) > 0)) return true;
    for (int i = 0; i < structure.num_nodes(); ++i) {
      if (i == support_nodes[0] || i == support_nodes[1] || i == support_nodes[2]) continue;
      if (-down.dot(point.positions.col(i) - anchor) < -1e-9) return true;
    }
    return false;
  };
  bool current_below = below_ground(current);
  Positions current_tangent;
  if (!current_below && !tangent(current, &current_tangent)) {
    result.message = "the state before the step is at a fold (singular grounded Hessian)";
    FinishRamp(current.lambda, current.positions, current.evaluation, &result);
    return result;
  }
  double rate = kNaN;  // below ground only
  auto probe_rate = [&] {
    rate = kNaN;
    Point probe;
    if (current.lambda < 1 &&
        solve(std::min(1.0, current.lambda + options.min_step), current.positions, &probe)) {
      rate = AlignedMaxDistance(probe.positions, current.positions) / (probe.lambda - current.lambda);
    }
  };
  if (current_below) probe_rate();
  // A trial point at λ from the current point: converged, stable, with a tangent (above ground),
  // and consistent with the current point (the test above; below ground main's rate test).
  double trial_move = kNaN;
  auto try_step = [&](double lambda, Point* trial, Positions* trial_tangent) {
    if (!solve(lambda, current.positions, trial)) return false;
    trial_move = AlignedMaxDistance(trial->positions, current.positions);
    if (current_below) {
      const double step = lambda - current.lambda;
      const double allowed = std::isfinite(rate) ? options.max_correction_ratio * 2 * rate * step +
                                                       options.corrector_floor
                                                 : options.corrector_floor;
      if (!(trial_move <= allowed)) return false;
      if (!below_ground(*trial) && !tangent(*trial, trial_tangent)) return false;
      return true;
    }
    if (!tangent(*trial, trial_tangent)) return false;
    return consistent(current, current_tangent, *trial, *trial_tangent, trial_move);
  };
  auto accept = [&](Point* trial, Positions* trial_tangent) {
    ++result.steps;
    record(*trial);
    note_crossing(current, *trial, false);
    const double step = trial->lambda - current.lambda;
    const bool was_below = current_below;
    current = std::move(*trial);
    current_tangent = std::move(*trial_tangent);
    current_below = below_ground(current);
    if (current_below && was_below) {
      rate = std::max(trial_move / step, std::isfinite(rate) ? 0.5 * rate : 0.0);
    } else if (current_below) {
      probe_rate();
    }
  };
  const double smallest_step = kSmallestResolvingStep * options.min_step;
  double h = std::min(options.initial_step, options.max_step);
  constexpr int kMaxSteps = 100000;
  for (int guard = 0; current.lambda < 1 && guard < kMaxSteps; ++guard) {
    const double step = std::min(h, 1.0 - current.lambda);
    const double lambda = (1.0 - current.lambda <= h) ? 1.0 : current.lambda + step;
    Point trial;
    Positions trial_tangent;
    if (try_step(lambda, &trial, &trial_tangent)) {
      const bool tested = !current_below;
      accept(&trial, &trial_tangent);
      // A doubled step whose mismatch the cubic rate (8 x) puts over the tolerance is not doubled.
      if (!tested || 8 * last_mismatch <= hermite_tolerance) {
        h = std::min(2 * h, options.max_step);
      }
      continue;
    }
    ++result.rejected_steps;
    if (step > options.min_step) {
      h = std::max(0.5 * step, options.min_step);
      continue;
    }
    // The branch ends within min_step. The end is located by bisection in λ with the steps'
    // corrector and test (each accepted point a path point) until the path's predicted move to
    // the bracket's far end is under snap_distance / 2, or the bracket is min_step / 4096 wide;
    // the robot lands at the bracket's end: a fold's jump stays finite as the bracket shrinks, a
    // continuous (steep) path's landing is within snap_distance and is followed on.
    double far = current_below ? std::min(1.0, current.lambda + 2 * options.min_step) : lambda;
    while (!current_below && far - current.lambda > smallest_step &&
           (far - current.lambda) * largest_node_norm(current_tangent) >=
               0.5 * options.snap_distance) {
      const double mid = 0.5 * (current.lambda + far);
      if (try_step(mid, &trial, &trial_tangent)) {
        accept(&trial, &trial_tangent);
      } else {
        ++result.rejected_steps;
        far = mid;
      }
    }
    // Newton from the branch's end may fail there (a near-singular Hessian along the jump): the
    // landing is then tried at twice the distance, up to 2 min_step past the end (main's landing).
    Point landed;
    bool found = false;
    for (double d = far - current.lambda;; d *= 2) {
      const double at = std::min(1.0, current.lambda + d);
      if (solve(at, current.positions, &landed)) {
        found = true;
        break;
      }
      if (at >= 1.0 || d >= 2 * options.min_step) break;
    }
    if (!found) {
      result.message = "the path ends at fraction " + Fmt(current.lambda) +
                       " and no stable grounded equilibrium was found just past it";
      break;
    }
    Positions landed_tangent;
    const bool landed_below = below_ground(landed);
    if (!landed_below && !tangent(landed, &landed_tangent)) {
      result.message = "the path lands at fraction " + Fmt(landed.lambda) +
                       " on a fold (singular grounded Hessian)";
      break;
    }
    record(landed);
    const double jump = AlignedMaxDistance(current.positions, landed.positions);
    if (jump > options.snap_distance) {
      result.snaps.push_back({.fraction = current.lambda,
                              .jump = jump,
                              .score_before = current.evaluation.score,
                              .score_after = landed.evaluation.score});
      if (std::isnan(result.fold_fraction)) result.fold_fraction = current.lambda;
      result.max_jump = std::max(result.max_jump, jump);
      note_crossing(current, landed, true);
    } else {
      ++result.continued_branch_ends;
      note_crossing(current, landed, false);
    }
    ++result.steps;
    current = std::move(landed);
    current_tangent = std::move(landed_tangent);
    current_below = landed_below;
    if (current_below) probe_rate();
    h = std::max(options.min_step, std::min(options.initial_step, options.max_step) / 16);
  }
  FinishRamp(current.lambda, current.positions, current.evaluation, &result);
  return result;
}

// ---- Options ------------------------------------------------------------------------------------

bool RobustnessOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "robustness: " + m;
    return false;
  };
  if (!(std::isfinite(actuator_error) && actuator_error >= 0)) {
    return bad("actuator_error = " + Fmt(actuator_error) + " N; must be finite and >= 0");
  }
  if (!(stiffness_error >= 0 && stiffness_error < 1)) {
    return bad("stiffness_error = " + Fmt(stiffness_error) + "; must be in [0, 1)");
  }
  if (!(rest_length_error >= 0 && rest_length_error < 1)) {
    return bad("rest_length_error = " + Fmt(rest_length_error) + "; must be in [0, 1)");
  }
  if (!std::isfinite(force_min)) return bad("force_min = " + Fmt(force_min) + " N; must be finite");
  if (samples < 0) return bad("samples = " + std::to_string(samples) + "; must be >= 0");
  if (!(min_valid_fraction >= 0 && min_valid_fraction <= 1)) {
    return bad("min_valid_fraction = " + Fmt(min_valid_fraction) + "; must be in [0, 1]");
  }
  if (threads < 1) return bad("threads = " + std::to_string(threads) + "; must be >= 1");
  return true;
}

bool LandingMasses::IsValid(int num_rods, int num_nodes, int num_cables, std::string* why) const {
  if (static_cast<int>(rod_masses.size()) != num_rods) {
    if (why) {
      *why = "step check: landing.rod_masses has " + std::to_string(rod_masses.size()) +
             " masses; must have one per rod (" + std::to_string(num_rods) + ")";
    }
    return false;
  }
  for (size_t i = 0; i < rod_masses.size(); ++i) {
    if (!(std::isfinite(rod_masses[i]) && rod_masses[i] > 0)) {
      if (why) {
        *why = "step check: landing.rod_masses[" + std::to_string(i) + "] = " + Fmt(rod_masses[i]) +
               " kg; must be finite and > 0";
      }
      return false;
    }
  }
  std::string model_why;
  if (!mass_model.IsValid(num_nodes, num_cables, &model_why)) {
    if (why) *why = "step check: landing.mass_model: " + model_why;
    return false;
  }
  if (!mass_model.has_gravity()) {
    if (why) *why = "step check: landing.mass_model.gravity = (0, 0, 0); must not be zero (the landing's)";
    return false;
  }
  return true;
}

LandingMasses LandingMassesOf(const Structure& robot, double gravity, std::string description) {
  LandingMasses masses;
  for (const Rod& rod : robot.rods()) masses.rod_masses.push_back(rod.mass);
  masses.mass_model = robot.mass_model();
  masses.mass_model.gravity = Eigen::Vector3d(0, 0, -gravity);
  masses.description = std::move(description);
  return masses;
}

Structure WithLandingMasses(const Structure& structure, const LandingMasses& masses) {
  std::string why;
  if (!masses.IsValid(structure.num_rods(), structure.num_nodes(), structure.num_cables(), &why)) {
    throw std::invalid_argument(why);
  }
  return structure.WithMasses(masses.rod_masses, masses.mass_model);
}

bool StepCheckOptions::IsValid(std::string* why) const {
  auto bad = [&](const std::string& m) {
    if (why) *why = "step check: " + m;
    return false;
  };
  if (!(std::isnan(min_node_height) || (std::isfinite(min_node_height) && min_node_height >= 0))) {
    return bad("min_node_height = " + Fmt(min_node_height) +
               " m; must be finite and >= 0 (or NaN: the rod radius); below 0 a node under the "
               "support plane would count as standing");
  }
  if (!(std::isfinite(branch_tolerance) && branch_tolerance > 0)) {
    return bad("branch_tolerance = " + Fmt(branch_tolerance) + " m; must be finite and > 0");
  }
  if (!(std::isfinite(min_stability_margin) && min_stability_margin >= 0)) {
    return bad("min_stability_margin = " + Fmt(min_stability_margin) +
               " N/m; must be finite and >= 0");
  }
  if (std::isnan(min_rod_gap) || min_rod_gap == kInf) {
    return bad("min_rod_gap = " + Fmt(min_rod_gap) + " m; must be finite or -infinity");
  }
  for (const auto& [name, value] : {std::pair<const char*, double>{"min_cable_length", min_cable_length},
                                    {"max_cable_length", max_cable_length}}) {
    if (!(std::isnan(value) || (std::isfinite(value) && value > 0))) {
      return bad(std::string(name) + " = " + Fmt(value) +
                 " m; must be finite and > 0 (or NaN: unbounded)");
    }
  }
  if (min_cable_length > max_cable_length) {
    return bad("min_cable_length = " + Fmt(min_cable_length) + " m > max_cable_length = " +
               Fmt(max_cable_length) + " m; must be min <= max");
  }
  if (!ramp.IsValid(why)) return false;
  if (!robustness.IsValid(why)) return false;
  return true;
}

// ---- Report
// ---------------------------------------------------------------------------------------

std::string StepReport::Reason() const {
  std::string joined;
  for (const std::string& f : failures) joined += (joined.empty() ? "" : "; ") + f;
  return joined;
}

std::string StepReport::BriefReport() const {
  std::ostringstream os;
  os.precision(4);
  os << (passed ? "step passes" : "step fails: " + Reason()) << " | score " << score << " m";
  if (standing_checked) os << ", lowest node " << min_node_height << " m";
  if (reachability_checked) {
    os << ", reachable " << (reachable ? "yes" : "no") << ", tipping at " << tipping_fraction
       << ", path margin " << path_min_stability_margin << " N/m, path rod gap " << path_min_rod_gap
       << " m";
    if (path_min_cable >= 0) {
      os << ", path cables " << path_min_cable_length << " to " << path_max_cable_length << " m";
    }
  }
  if (viability_checked) {
    os << ", " << (viable ? "viable" : "not viable") << " on landing (" << viability_masses << ", "
       << viability_total_mass << " kg)";
  } else if (!viability_note.empty()) {
    os << ", landing not checked: " << viability_note;
  }
  if (robustness_checked) {
    os << ", robust bound " << robust_bound << " m, p95 " << robust_p95 << " m (" << robust_samples
       << " samples)";
  }
  return os.str();
}

// ---- The step check -----------------------------------------------------------------------------

namespace {

// SplitMix64: the per-sample streams (sample i depends only on (seed, i)).
std::uint64_t SplitMix(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
double Uniform(std::uint64_t* state) {  // in [-1, 1)
  return 2.0 * (static_cast<double>(SplitMix(state) >> 11) * 0x1.0p-53) - 1.0;
}

// One perturbation of the step: relative stiffness and rest-length errors, force error.
struct Perturbation {
  Eigen::VectorXd force;      // N, added (then clipped)
  Eigen::VectorXd stiffness;  // relative
  Eigen::VectorXd rest;       // relative
};

Structure Perturbed(const Structure& structure, const Perturbation& p) {
  std::vector<Cable> cables = structure.cables();
  for (int c = 0; c < static_cast<int>(cables.size()); ++c) {
    cables[c].stiffness *= 1 + p.stiffness[c];
    cables[c].rest_length *= 1 + p.rest[c];
  }
  return Structure(structure.node_names(), structure.initial_positions(), structure.rods(),
                   std::move(cables), structure.mass_model());
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const double position = p * (static_cast<double>(values.size()) - 1);
  const auto below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(values.size() - 1, below + 1);
  const double t = position - static_cast<double>(below);
  if (t == 0 || values[below] == values[above]) return values[below];
  return values[below] + t * (values[above] - values[below]);
}

// The perturbations of the sampled check: sample i from (seed, i) only.
std::vector<Perturbation> DrawPerturbations(const RobustnessOptions& r, int cables) {
  std::vector<Perturbation> perturbations(r.samples);
  for (int i = 0; i < r.samples; ++i) {
    std::uint64_t state =
        r.seed * 0xD1B54A32D192ED03ULL + static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ULL;
    SplitMix(&state);
    Perturbation& p = perturbations[i];
    p.force.resize(cables);
    p.stiffness.resize(cables);
    p.rest.resize(cables);
    for (int c = 0; c < cables; ++c) {
      p.force[c] = r.actuator_error * Uniform(&state);
      p.stiffness[c] = r.stiffness_error * Uniform(&state);
      p.rest[c] = r.rest_length_error * Uniform(&state);
    }
  }
  return perturbations;
}

// The robustness samples' RampOptions::path_residual_tolerance when unset, in residual_tolerance
// (1e-5 N at the default 1e-8 N; at most 1e-3 N, and 0, residual_tolerance itself, when that is
// looser): −8 % of the check's time on the built-in robust answers.
constexpr double kSamplePathTolerance = 1000;
double SamplePathTolerance(const RampOptions& ramp) {
  if (ramp.path_residual_tolerance > 0) return ramp.path_residual_tolerance;
  const double loose = std::min(1e-3, kSamplePathTolerance * ramp.residual_tolerance);
  return loose >= ramp.residual_tolerance ? loose : 0.0;
}
// RampShortcuts::near_warm_distance of the warm-started samples.
constexpr double kNearWarmDistance = 0.05;

// The perturbed ramps of one step from the checker's state before the step: the plain ramp of
// every sample, or (warm_start, weightless) each warm-started from the nominal ramp with the
// same options (RampShortcuts), which is followed once here.
class SampleRunner {
 public:
  // ramp: the samples' step control and tolerances as given (each sample a plain ramp), instead
  // of options().ramp with initial_step max(initial_step, 0.5) and max_step 1.
  SampleRunner(const StepChecker& checker, const Eigen::VectorXd& actuation, int face, int edge,
               bool warm_start, const RampOptions* ramp = nullptr)
      : checker_(checker), actuation_(actuation), face_(face), edge_(edge) {
    const StepCheckOptions& o = checker.options();
    gravity_ = checker.structure().mass_model().has_gravity();
    if (gravity_) support_nodes_ = ClosedFaceNodes(checker.structure(), *o.evaluation.support_face);
    ramp_ = ramp ? *ramp : o.ramp;
    ramp_.standing_face = o.check_standing ? face : -1;
    ramp_.min_node_height = checker.min_node_height();
    ramp_.compute_margin = false;
    ramp_.find_tipping = false;
    if (!ramp) {
      ramp_.initial_step = std::max(o.ramp.initial_step, 0.5);
      ramp_.max_step = 1.0;
    }
    ramp_.record_points = false;
    if (!ramp) ramp_.path_residual_tolerance = SamplePathTolerance(ramp_);
    if (warm_start && !gravity_ && !ramp) {
      FollowRampImpl(checker.structure(), checker.start_actuation(), checker.start_positions(),
                     actuation, o.evaluation, ramp_,
                     {.record_warm = &warm_,
                      .record_start = &start_,
                      .corrected_start = checker.ramp_start(),
                      .record_landings = &landings_});
      have_start_ = start_.tangent != nullptr;
      shortcuts_ = {.warm = &warm_};
      shortcuts_.approach_terminal_switch = true;
      shortcuts_.evaluate_end_only = true;
      shortcuts_.cubic_step_growth = true;
      shortcuts_.skip_warm_rejections = true;
      shortcuts_.near_warm_distance = kNearWarmDistance;
      warm_path_ = true;
    }
  }

  RobustSample Run(const Perturbation& p, const std::vector<LandedState>* landings = nullptr,
                   std::vector<LandedState>* record_landings = nullptr) const {
    const StepCheckOptions& o = checker_.options();
    const int cables = checker_.structure().num_cables();
    RobustSample out;
    // (Without stiffness and rest-length errors the sample's structure is the checker's: the
    // same values, not built again.)
    std::optional<Structure> rebuilt;
    if (!p.stiffness.isZero(0) || !p.rest.isZero(0)) {
      rebuilt.emplace(Perturbed(checker_.structure(), p));
    }
    const Structure& perturbed = rebuilt ? *rebuilt : checker_.structure();
    Eigen::VectorXd forces = actuation_ + p.force;
    for (int c = 0; c < cables; ++c) forces[c] = std::max(forces[c], o.robustness.force_min);
    const RampResult path =
        gravity_ ? FollowGroundedRamp(perturbed, checker_.start_actuation(),
                                      checker_.start_positions(), forces, support_nodes_,
                                      o.ground_contact, o.evaluation, ramp_)
                 : FollowRampImpl(perturbed, checker_.start_actuation(),
                                  checker_.start_positions(), forces, o.evaluation, ramp_,
                                  SampleShortcuts(p, landings, record_landings));
    if (!path.completed) return out;
    out.score = path.end_evaluation.score;
    out.smooth = path.smooth;
    out.same_edge = path.end_evaluation.face == face_ && path.end_evaluation.edge == edge_;
    out.max_jump = path.max_jump;
    out.fold_fraction = path.fold_fraction;
    out.warm_landings = path.warm_landings;
    // The stroke over the ramp's accepted points (RampResult's per-cable extremes); a NaN bound
    // (that side unbounded) compares false.
    if (path.cable_min_length.size() == cables && !checker_.stroke_cables().empty()) {
      out.min_cable_length = kInf;
      out.max_cable_length = -kInf;
      for (const int c : checker_.stroke_cables()) {
        out.min_cable_length = std::min(out.min_cable_length, path.cable_min_length[c]);
        out.max_cable_length = std::max(out.max_cable_length, path.cable_max_length[c]);
      }
    }
    const bool within_stroke = !(out.min_cable_length < o.min_cable_length) &&
                               !(out.max_cable_length > o.max_cable_length);
    out.valid = path.smooth && (o.min_rod_gap == -kInf || path.min_rod_gap >= o.min_rod_gap) &&
                (!o.check_standing || path.min_node_height >= checker_.min_node_height()) &&
                within_stroke;
    return out;
  }

  // The shortcuts of one sample: the nominal start when the sample's structure is the nominal
  // one at λ = 0 (no stiffness or rest-length error).
  RampShortcuts SampleShortcuts(const Perturbation& p, const std::vector<LandedState>* landings,
                                std::vector<LandedState>* record_landings) const {
    RampShortcuts shortcuts = shortcuts_;
    if (have_start_ && p.stiffness.isZero(0) && p.rest.isZero(0)) shortcuts.start = &start_;
    if (warm_path_) {
      shortcuts.landings = landings && !landings->empty() ? landings : nullptr;
      shortcuts.record_landings = record_landings;
    }
    return shortcuts;
  }

  // Every perturbation on `threads` threads; the outcomes do not depend on the thread count.
  std::vector<RobustSample> RunAll(const std::vector<Perturbation>& perturbations,
                                   int threads) const {
    const int samples = static_cast<int>(perturbations.size());
    std::vector<RobustSample> outcomes(samples);
    // Warm-started path: the first kPilotSamples samples run first, one after the other, with the
    // nominal ramp's landings; the landings they find by the energy-descending solve join those
    // for the other samples (the same for any thread count).
    std::vector<LandedState> landings = landings_;
    const int pilots = warm_path_ ? std::min(kPilotSamples, samples) : 0;
    for (int i = 0; i < pilots; ++i) {
      std::vector<LandedState> found;
      outcomes[i] = Run(perturbations[i], &landings_, &found);
      for (LandedState& w : found) landings.push_back(std::move(w));
    }
    std::atomic<int> next{pilots};
    auto worker = [&] {
      for (int i; (i = next.fetch_add(1)) < samples;) {
        outcomes[i] = Run(perturbations[i], &landings);
      }
    };
    threads = std::min(threads, samples);
    if (threads <= 1) {
      worker();
    } else {
      std::vector<std::thread> pool;
      for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
      for (auto& t : pool) t.join();
    }
    return outcomes;
  }

 private:
  const StepChecker& checker_;
  const Eigen::VectorXd& actuation_;
  int face_, edge_;
  bool gravity_ = false;
  std::array<int, 3> support_nodes_{-1, -1, -1};
  RampOptions ramp_;
  std::vector<WarmPoint> warm_;
  // Samples run before the others to collect landings (warm-started path).
  static constexpr int kPilotSamples = 16;
  std::vector<LandedState> landings_;  // the nominal ramp's landed states
  bool warm_path_ = false;           // warm-started samples (the nominal ramp was followed)
  Linearisation start_;  // the nominal ramp's corrected start
  bool have_start_ = false;
  RampShortcuts shortcuts_;
};

}  // namespace

StepChecker::StepChecker(const Structure& structure, const StepCheckOptions& options)
    : structure_(structure), options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument(why);
  if (!options_.evaluation.IsValid(structure_, &why))
    throw std::invalid_argument("step check: " + why);
  min_node_height_ = options_.min_node_height;
  if (std::isnan(min_node_height_)) {
    min_node_height_ = 0;
    for (const Rod& rod : structure_.rods())
      min_node_height_ = std::max(min_node_height_, rod.radius);
  }
  const int cables = structure_.num_cables();
  std::vector<bool> listed(cables, false);
  for (size_t i = 0; i < options_.stroke_cables.size(); ++i) {
    const int c = options_.stroke_cables[i];
    if (c < 0 || c >= cables || listed[c]) {
      throw std::invalid_argument(
          "step check: stroke_cables[" + std::to_string(i) + "] = " + std::to_string(c) +
          (c >= 0 && c < cables ? " is listed twice; each cable at most once"
                                : "; must be a cable index in [0, " + std::to_string(cables - 1) + "]"));
    }
    listed[c] = true;
  }
  stroke_cables_ = options_.stroke_cables;
  if (stroke_cables_.empty()) {
    for (int c = 0; c < cables; ++c) stroke_cables_.push_back(c);
  }
  start_actuation_ = options_.start.actuation.size() == 0
                         ? Eigen::VectorXd::Zero(structure_.num_cables())
                         : options_.start.actuation;
  ValidateActuation(structure_, start_actuation_);
  gravity_ = structure_.mass_model().has_gravity();
  if (gravity_) {
    if (!options_.evaluation.support_face) {
      throw std::invalid_argument(
          "step check: the structure has gravity; evaluation.support_face must name the face it "
          "stands on");
    }
    if (!options_.viability.IsValid(&why)) throw std::invalid_argument("step check: " + why);
    if (options_.landing) {
      throw std::invalid_argument(
          "step check: landing masses given for a structure with gravity; they are for a "
          "weightless one (with gravity the structure's own masses are the landing's)");
    }
    support_nodes_ = ClosedFaceNodes(structure_, *options_.evaluation.support_face);
    GroundedStaticsOptions grounded;
    grounded.support_nodes = support_nodes_;
    grounded.contact = options_.ground_contact;
    grounded.residual_tolerance = options_.ramp.residual_tolerance;
    SolveOptions solve;
    if (options_.start.positions.cols() != 0) {
      CheckPositions(structure_, options_.start.positions, "step check start");
      solve.start = options_.start.positions;
    } else {
      // From the weightless equilibrium (for zero forces the expanded octahedron), not from the
      // structure's initial positions: those need not stand on the face.
      const EquilibriumResult weightless =
          NewtonSolver({.residual_tolerance = options_.ramp.residual_tolerance})
              .Solve(structure_, start_actuation_);
      if (weightless.converged()) solve.start = weightless.positions;
    }
    const EquilibriumResult solved =
        GroundedNewtonSolver(grounded).Solve(structure_, start_actuation_, solve);
    if (!solved.converged()) {
      throw std::invalid_argument(
          "step check: the state before the step (grounded Newton on face " +
          std::to_string(*options_.evaluation.support_face) + ") did not converge: " + solved.message);
    }
    const GroundReactions ground = ComputeGroundReactions(
        structure_, start_actuation_, solved.positions, support_nodes_, options_.ground_contact);
    if (ground.below_ground) {
      throw std::invalid_argument(
          "step check: the state before the step does not stand on face " +
          std::to_string(*options_.evaluation.support_face) + " under its weight (CoM height " +
          Fmt(ground.com_height) + " m, lowest node " + Fmt(ground.min_node_height) +
          " m: it folds through the ground)");
    }
    start_positions_ = solved.positions;
  } else if (options_.start.positions.cols() == 0) {
    const NewtonSolver newton({.residual_tolerance = options_.ramp.residual_tolerance});
    const EquilibriumResult solved = newton.Solve(structure_, start_actuation_);
    if (!solved.converged()) {
      throw std::invalid_argument(
          "step check: the state before the step (Newton from the initial "
          "positions) did not converge: " +
          solved.message);
    }
    start_positions_ = solved.positions;
  } else {
    CheckPositions(structure_, options_.start.positions, "step check start");
    start_positions_ = options_.start.positions;
  }
  // A weightless structure's landing is checked on the robot the landing masses make (with
  // gravity they are refused above).
  if (options_.landing) {
    landing_robot_ = std::make_shared<const Structure>(WithLandingMasses(structure_, *options_.landing));
  }
  if (!gravity_ && (options_.check_reachability || options_.check_robustness)) {
    const RampSystem system(structure_, start_actuation_, start_actuation_);
    auto start = std::make_shared<RampStartState>();
    RampResult unused;
    start->iterations = CorrectRampStart(structure_, system, start_actuation_, start_positions_,
                                         options_.ramp, &start->lin, &unused);
    if (start->iterations >= 0) {
      if (options_.check_reachability && options_.ramp.compute_margin) {
        start->margin = MarginFromHessian(structure_, start->lin.positions, *start->lin.tangent,
                                          start->lin.hessian, &start->margin_vector);
        start->has_margin = true;
      }
      ramp_start_ = std::move(start);
    }
  }
}

StepReport StepChecker::Check(const Eigen::VectorXd& actuation, const Positions& positions) const {
  const auto t0 = std::chrono::steady_clock::now();
  ValidateActuation(structure_, actuation);
  CheckPositions(structure_, positions, "step check");
  const StepCheckOptions& o = options_;
  StepReport report;
  report.standing_checked = o.check_standing;
  report.reachability_checked = o.check_reachability;
  report.robustness_checked = o.check_robustness;

  const Evaluation ev = Evaluate(structure_, positions, o.evaluation);
  report.score = ev.score;
  report.face = ev.face;
  report.edge = ev.edge;
  const Eigen::VectorXd lengths = CableLengths(structure_, positions);
  // The stroke at the answer; a cable outside the bounds fails the step (the first such cable
  // below and above).
  const double stroke_lo = o.min_cable_length, stroke_hi = o.max_cable_length;
  auto stroke_text = [&] {
    std::ostringstream text;
    text << "[" << (std::isnan(stroke_lo) ? "-" : Fmt(stroke_lo)) << ", "
         << (std::isnan(stroke_hi) ? "-" : Fmt(stroke_hi)) << "] m";
    return text.str();
  };
  int short_cable = -1, long_cable = -1;  // at the answer, outside the stroke
  if (!stroke_cables_.empty()) {
    report.min_cable_length = kInf;
    report.max_cable_length = -kInf;
    report.min_length_over_rest = kInf;
    report.max_length_over_rest = -kInf;
  }
  for (const int c : stroke_cables_) {
    const double ratio = lengths[c] / structure_.cable(c).rest_length;
    report.min_cable_length = std::min(report.min_cable_length, lengths[c]);
    report.max_cable_length = std::max(report.max_cable_length, lengths[c]);
    report.min_length_over_rest = std::min(report.min_length_over_rest, ratio);
    report.max_length_over_rest = std::max(report.max_length_over_rest, ratio);
    if (short_cable < 0 && lengths[c] < stroke_lo) short_cable = c;
    if (long_cable < 0 && lengths[c] > stroke_hi) long_cable = c;
  }
  for (const int c : {short_cable, long_cable}) {
    if (c < 0) continue;
    report.failures.push_back("stroke: " + structure_.CableLabel(c) + " is " + Fmt(lengths[c]) +
                              " m long at the answer; the stroke is " + stroke_text());
  }
  // With gravity: the grounded statics' residual, stability and gradients.
  std::unique_ptr<GroundedSensitivity> grounded;
  if (gravity_) {
    grounded = std::make_unique<GroundedSensitivity>(structure_, actuation, positions, support_nodes_,
                                                     o.ground_contact, kInf);
    const double residual = grounded->residual();
    if (!(residual <= 1e-3)) {
      report.failures.push_back("equilibrium: residual force on the ground " + Fmt(residual) +
                                " N > 1e-3 N");
    }
    report.stability_margin = GroundedStabilityMargin(structure_, actuation, positions,
                                                      support_nodes_, options_.ground_contact);
    if (o.check_reachability && grounded->stability() != Stability::kStable) {
      report.failures.push_back(std::string("stability: the grounded equilibrium is ") +
                                ToString(grounded->stability()));
    } else if (o.check_reachability && !(report.stability_margin > o.min_stability_margin)) {
      report.failures.push_back("stability: margin " + Fmt(report.stability_margin) +
                                " N/m at the grounded answer; must be > " +
                                Fmt(o.min_stability_margin));
    }
  } else {
    report.stability_margin = StabilityMargin(structure_, actuation, positions);
    const double residual = MaxResidualForce(structure_, positions, actuation);
    if (!(residual <= 1e-3)) {
      report.failures.push_back("equilibrium: residual force " + Fmt(residual) + " N > 1e-3 N");
    }
    if (o.check_reachability && !(report.stability_margin > o.min_stability_margin)) {
      report.failures.push_back("stability: margin " + Fmt(report.stability_margin) +
                                " N/m at the answer; must be > " + Fmt(o.min_stability_margin));
    }
  }
  // The ramp of this structure (weightless, or on the ground with gravity).
  auto follow = [&](const Structure& structure, const Eigen::VectorXd& forces,
                    const RampOptions& ramp_options) {
    return gravity_ ? FollowGroundedRamp(structure, start_actuation_, start_positions_, forces,
                                         support_nodes_, o.ground_contact, o.evaluation, ramp_options)
                    : FollowRampImpl(structure, start_actuation_, start_positions_, forces,
                                     o.evaluation, ramp_options,
                                     {.corrected_start = ramp_start_.get()});
  };
  Positions tipping_positions;  // the ramp's tipping point, when found

  report.required_node_height = min_node_height_;
  if (o.check_standing) {
    const StandingResult standing = CheckStanding(structure_, positions, ev.face, min_node_height_);
    report.standing = standing.standing;
    report.min_node_height = standing.min_node_height;
    report.lowest_node = standing.lowest_node;
    if (!standing.standing) {
      report.failures.push_back("standing: node " + std::to_string(standing.lowest_node) + " is " +
                                Fmt(standing.min_node_height) + " m above the plane of face " +
                                std::to_string(ev.face) + " (needs >= " + Fmt(min_node_height_) +
                                " m)");
    }
  }

  RampOptions ramp = o.ramp;
  ramp.standing_face = o.check_standing ? ev.face : -1;
  ramp.min_node_height = min_node_height_;
  if (o.check_reachability) {
    const RampResult path = follow(structure_, actuation, ramp);
    tipping_positions = path.tipping_positions;
    report.path_steps = path.steps;
    report.path_corrector_iterations = path.corrector_iterations;
    report.path_rejected_steps = path.rejected_steps;
    report.path_min_stability_margin = path.min_stability_margin;
    report.path_min_margin_fraction = path.min_margin_fraction;
    report.path_min_rod_gap = path.min_rod_gap;
    report.path_min_node_height = path.min_node_height;
    if (path.cable_min_length.size() == structure_.num_cables() && !stroke_cables_.empty()) {
      report.path_min_cable_length = kInf;
      report.path_max_cable_length = -kInf;
      report.path_min_length_over_rest = kInf;
      report.path_max_length_over_rest = -kInf;
      for (const int c : stroke_cables_) {
        const double rest = structure_.cable(c).rest_length;
        if (path.cable_min_length[c] < report.path_min_cable_length) {
          report.path_min_cable_length = path.cable_min_length[c];
          report.path_min_cable = c;
          report.path_min_cable_fraction = path.cable_min_length_fraction[c];
        }
        if (path.cable_max_length[c] > report.path_max_cable_length) {
          report.path_max_cable_length = path.cable_max_length[c];
          report.path_max_cable = c;
          report.path_max_cable_fraction = path.cable_max_length_fraction[c];
        }
        report.path_min_length_over_rest =
            std::min(report.path_min_length_over_rest, path.cable_min_length[c] / rest);
        report.path_max_length_over_rest =
            std::max(report.path_max_length_over_rest, path.cable_max_length[c] / rest);
      }
    }
    report.fold_fraction = path.fold_fraction;
    report.snap_jump = path.max_jump;
    report.snaps = static_cast<int>(path.snaps.size());
    report.tipping_fraction = path.tipping_fraction;
    report.tipping_slope = path.tipping_slope;
    report.tipping_by_snap = path.tipping_by_snap;
    report.tipping_positions = path.tipping_positions;
    report.tipping_point_fraction = path.tipping_point_fraction;
    report.tipping_face = path.tipping_face;
    report.tipping_edge = path.tipping_edge;
    if (path.tipping_positions.cols() == structure_.num_nodes()) {
      const Evaluation at_tipping = Evaluate(structure_, path.tipping_positions, o.evaluation);
      try {
        report.landing = PredictLanding(structure_, path.tipping_positions, at_tipping.face,
                                        at_tipping.edge);
      } catch (const std::invalid_argument&) {
        // No node can touch down (a degenerate shape): the landing stays not computed.
      }
    }
    report.reachable_score = path.end_evaluation.score;
    report.reachable_face = path.end_evaluation.face;
    report.reachable_edge = path.end_evaluation.edge;
    if (path.end_positions.cols() == positions.cols()) {
      report.branch_distance = AlignedMaxDistance(path.end_positions, positions);
    }
    bool ok = path.smooth;
    if (!path.completed) {
      report.failures.push_back("reachability: " + path.message);
    } else if (!path.smooth) {
      report.failures.push_back("reachability: " + path.message);
    }
    if (path.completed && !(report.branch_distance <= o.branch_tolerance)) {
      ok = false;
      report.failures.push_back(
          "not reachable: the solver's equilibrium is another branch (the ramp "
          "ends " +
          Fmt(report.branch_distance) + " m away, at score " + Fmt(report.reachable_score) + " m)");
    }
    if (!(path.min_stability_margin > o.min_stability_margin)) {
      ok = false;
      report.failures.push_back("reachability: stability margin " + Fmt(path.min_stability_margin) +
                                " N/m at fraction " + Fmt(path.min_margin_fraction) +
                                "; must be > " + Fmt(o.min_stability_margin));
    }
    if (o.min_rod_gap > -kInf && path.min_rod_gap < o.min_rod_gap) {
      ok = false;
      report.failures.push_back(
          "reachability: rods " + Fmt(path.min_rod_gap) + " m apart (surface gap) at fraction " +
          Fmt(path.min_rod_gap_fraction) + "; must be >= " + Fmt(o.min_rod_gap));
    }
    if (o.check_standing && path.min_node_height < min_node_height_) {
      ok = false;
      report.failures.push_back("reachability: face " + std::to_string(ev.face) +
                                " stops being a face of the hull at fraction " +
                                Fmt(path.min_node_height_fraction) + " (node height " +
                                Fmt(path.min_node_height) + " m)");
    }
    // The stroke along the ramp, when the answer is within it on that side (else the answer's
    // failure says it).
    if (short_cable < 0 && report.path_min_cable >= 0 &&
        report.path_min_cable_length < stroke_lo) {
      ok = false;
      report.failures.push_back(
          "reachability: " + structure_.CableLabel(report.path_min_cable) + " is " +
          Fmt(report.path_min_cable_length) + " m long at fraction " +
          Fmt(report.path_min_cable_fraction) + " of the ramp; the stroke is " + stroke_text());
    }
    if (long_cable < 0 && report.path_max_cable >= 0 &&
        report.path_max_cable_length > stroke_hi) {
      ok = false;
      report.failures.push_back(
          "reachability: " + structure_.CableLabel(report.path_max_cable) + " is " +
          Fmt(report.path_max_cable_length) + " m long at fraction " +
          Fmt(report.path_max_cable_fraction) + " of the ramp; the stroke is " + stroke_text());
    }
    report.reachable = ok;
  }

  if (o.check_robustness) {
    const RobustnessOptions& r = o.robustness;
    const int cables = structure_.num_cables();
    // First order: every considered (face, edge) distance with its exact force gradient; the
    // stiffness and rest-length errors act as force errors k_c (l_c − l0_c)₊ ε_c and
    // −k_c l0_c η_c on taut cables (∂g/∂k_c = (l_c − l0_c)₊ ∇l_c, ∂g/∂l0_c = −k_c ∇l_c).
    std::vector<std::pair<int, int>> pairs;
    const int faces = static_cast<int>(structure_.closed_faces().size());
    for (int f = 0; f < faces; ++f) {
      if (o.evaluation.support_face && *o.evaluation.support_face != f) continue;
      for (int e = 0; e < 3; ++e) {
        if (o.evaluation.target_edge && *o.evaluation.target_edge != e) continue;
        pairs.emplace_back(f, e);
      }
    }
    Eigen::VectorXd stiffness_scale(cables), rest_scale(cables);
    for (int c = 0; c < cables; ++c) {
      const Cable& cable = structure_.cable(c);
      const double stretch = lengths[c] - cable.rest_length;
      stiffness_scale[c] = stretch > 0 ? cable.stiffness * stretch : 0.0;
      rest_scale[c] = stretch > 0 ? -cable.stiffness * cable.rest_length : 0.0;
    }
    Eigen::MatrixXd gradients;  // #cables × #pairs
    Eigen::VectorXd values(static_cast<int>(pairs.size()));
    bool have_gradients = false;
    try {
      if (grounded) {
        if (grounded->nonsingular()) {
          gradients.resize(cables, static_cast<int>(pairs.size()));
          for (int p = 0; p < static_cast<int>(pairs.size()); ++p) {
            gradients.col(p) = grounded->Gradient(EdgeDistanceFunction(pairs[p].first, pairs[p].second));
            values[p] = ev.distances[3 * pairs[p].first + pairs[p].second];
          }
          have_gradients = gradients.allFinite();
        }
      } else if (const EquilibriumSensitivity sensitivity(structure_, actuation, positions);
                 sensitivity.nonsingular()) {
        std::vector<EdgeDistanceFunction> functions;
        for (const auto& [f, e] : pairs) functions.emplace_back(f, e);
        std::vector<const PositionFunction*> pointers;
        for (const auto& fn : functions) pointers.push_back(&fn);
        gradients = sensitivity.Gradients(pointers);
        for (int p = 0; p < static_cast<int>(pairs.size()); ++p)
          values[p] = sensitivity.Value(functions[p]);
        have_gradients = gradients.allFinite();
      }
    } catch (const std::invalid_argument&) {
      have_gradients = false;
    }
    Perturbation corner;
    if (have_gradients) {
      report.robust_bound = kInf;
      for (int p = 0; p < static_cast<int>(pairs.size()); ++p) {
        double worst = values[p];
        Perturbation candidate{Eigen::VectorXd::Zero(cables), Eigen::VectorXd::Zero(cables),
                               Eigen::VectorXd::Zero(cables)};
        for (int c = 0; c < cables; ++c) {
          const double g = gradients(c, p);
          const double low = std::max(-r.actuator_error, r.force_min - actuation[c]);
          const double high = r.actuator_error;
          // Lower scores are better: the worst error raises the distance.
          const double force_change = g * low > g * high ? low : high;
          worst += std::max(g * low, g * high);
          const double gs = g * stiffness_scale[c], gr = g * rest_scale[c];
          worst += std::abs(gs) * r.stiffness_error + std::abs(gr) * r.rest_length_error;
          candidate.force[c] = force_change;
          candidate.stiffness[c] = gs > 0 ? r.stiffness_error : -r.stiffness_error;
          candidate.rest[c] = gr > 0 ? r.rest_length_error : -r.rest_length_error;
        }
        if (worst < report.robust_bound) {
          report.robust_bound = worst;
          corner = candidate;
        }
      }
    }

    const bool sample_ramps = (have_gradients && !r.Zero()) || r.samples > 0;
    std::optional<SampleRunner> runner;
    if (sample_ramps) runner.emplace(*this, actuation, ev.face, ev.edge, r.warm_start);
    if (have_gradients && !r.Zero()) report.robust_corner_score = runner->Run(corner).score;
    if (have_gradients && r.Zero()) report.robust_corner_score = report.score;

    if (r.samples > 0) {
      const std::vector<Perturbation> perturbations = DrawPerturbations(r, cables);
      const std::vector<RobustSample> outcomes = runner->RunAll(perturbations, r.threads);
      std::vector<double> scores, valid_scores;
      int valid = 0, same = 0;
      double linearisation_error = have_gradients ? 0.0 : kNaN;
      for (int i = 0; i < r.samples; ++i) {
        const RobustSample& out = outcomes[i];
        scores.push_back(out.score);
        valid_scores.push_back(out.valid ? out.score : kInf);
        valid += out.valid;
        same += out.same_edge;
        if (have_gradients && out.smooth && std::isfinite(out.score)) {
          const Perturbation& p = perturbations[i];
          double predicted = kInf;
          for (int q = 0; q < static_cast<int>(pairs.size()); ++q) {
            double v = values[q];
            for (int c = 0; c < cables; ++c) {
              const double force_change =
                  std::max(actuation[c] + p.force[c], r.force_min) - actuation[c];
              v += gradients(c, q) *
                   (force_change + stiffness_scale[c] * p.stiffness[c] + rest_scale[c] * p.rest[c]);
            }
            predicted = std::min(predicted, v);
          }
          linearisation_error = std::max(linearisation_error, std::abs(out.score - predicted));
        }
      }
      report.robust_samples = r.samples;
      report.robust_p95 = Percentile(scores, 0.95);
      report.robust_valid_p95 = Percentile(valid_scores, 0.95);
      report.robust_median = Percentile(scores, 0.5);
      report.robust_worst = *std::max_element(scores.begin(), scores.end());
      report.robust_valid_fraction = static_cast<double>(valid) / r.samples;
      report.robust_same_edge_fraction = static_cast<double>(same) / r.samples;
      report.robust_linearisation_error = linearisation_error;
      if (!(report.robust_valid_fraction >= r.min_valid_fraction)) {
        report.failures.push_back(
            "robustness: " + std::to_string(valid) + " of " + std::to_string(r.samples) +
            " error samples stay valid (the others snap, bring rods together or leave the "
            "stroke on their ramps); must be at least " +
            Fmt(100 * r.min_valid_fraction) + " %");
      }
    }
  }

  if (gravity_ || landing_robot_) {
    // Viability (step/landing_prediction.h). With gravity: the face the robot comes to rest on
    // after tipping over the answer's edge (the momentum-aware roll of the tipping-point shape;
    // the answer's shape when the ramp did not find the point), or the support face. Weightless
    // under the landing masses: the dynamics verification's prediction for the answer's
    // equilibrium on its score's face (the momentum-aware roll of the gravity-aware shape there,
    // of the weightless one when that does not converge or folds through the ground).
    report.viability_checked = true;
    const Structure& robot = gravity_ ? structure_ : *landing_robot_;
    report.viability_masses = gravity_ ? std::string("the model's own") : o.landing->description;
    report.viability_total_mass = robot.total_mass();
    report.viability_gravity = robot.mass_model().gravity.norm();
    try {
      ViabilityReport viability;
      if (gravity_) {
        const RestPrediction rest = RestViability(
            structure_, actuation, tipping_positions.cols() != 0 ? tipping_positions : positions,
            ev.face, ev.score < 0 ? ev.edge : -1, MomentumLandingOptions{}, o.viability);
        report.viability_nodes = rest.momentum_rest_nodes;
        viability = rest.viability;
      } else {
        DynamicsPredictionOptions predict;
        predict.viability = o.viability;
        const DynamicsPrediction p =
            PredictStepDynamics(*landing_robot_, actuation, positions, ev.face, predict);
        report.viability_nodes = p.rest_nodes;
        report.viability_from_gravity_shape = p.from_gravity_shape;
        viability = p.viability;
      }
      report.viable = viability.viable;
      report.viability_message = viability.message;
    } catch (const std::invalid_argument& e) {
      report.viable = false;
      report.viability_message = std::string("no landing prediction: ") + e.what();
    }
    if (!report.viable) {
      report.failures.push_back("viability: " + report.viability_message +
                                (gravity_ ? std::string() : " (landing on " + report.viability_masses + ")"));
    }
  } else if (!o.landing_note.empty()) {
    report.viability_note = o.landing_note;
  }

  report.passed = report.failures.empty();
  report.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

std::vector<RobustSample> StepChecker::RobustSamples(const Eigen::VectorXd& actuation,
                                                     const Positions& positions,
                                                     bool warm_start) const {
  ValidateActuation(structure_, actuation);
  CheckPositions(structure_, positions, "robust samples");
  const Evaluation ev = Evaluate(structure_, positions, options_.evaluation);
  const SampleRunner runner(*this, actuation, ev.face, ev.edge, warm_start);
  return runner.RunAll(DrawPerturbations(options_.robustness, structure_.num_cables()),
                       options_.robustness.threads);
}

std::vector<RobustSample> StepChecker::RobustSamples(const Eigen::VectorXd& actuation,
                                                     const Positions& positions,
                                                     const RampOptions& ramp) const {
  ValidateActuation(structure_, actuation);
  CheckPositions(structure_, positions, "robust samples");
  std::string why;
  if (!ramp.IsValid(&why)) throw std::invalid_argument("robust samples: " + why);
  const Evaluation ev = Evaluate(structure_, positions, options_.evaluation);
  const SampleRunner runner(*this, actuation, ev.face, ev.edge, false, &ramp);
  return runner.RunAll(DrawPerturbations(options_.robustness, structure_.num_cables()),
                       options_.robustness.threads);
}

RampOptions FineSampleRamp(const RampOptions& ramp, double factor) {
  if (!(std::isfinite(factor) && factor >= 1)) {
    throw std::invalid_argument("fine sample ramp: factor = " + Fmt(factor) +
                                "; must be finite and >= 1");
  }
  RampOptions fine = ramp;
  fine.initial_step = std::max(ramp.initial_step, 0.5) / factor;
  fine.max_step = 1.0 / factor;
  fine.min_step = ramp.min_step / factor;
  fine.corrector_floor = ramp.corrector_floor / factor;
  fine.path_residual_tolerance = SamplePathTolerance(ramp);
  return fine;
}

StepReport CheckStep(const Structure& structure, const Eigen::VectorXd& actuation,
                     const Positions& positions, const StepCheckOptions& options) {
  return StepChecker(structure, options).Check(actuation, positions);
}

}  // namespace tensegrity
