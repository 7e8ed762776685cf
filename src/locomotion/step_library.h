// The step library: for each class of transition (an orbit of (hull face, edge) under the
// symmetry group), the best step found by any of the registered search strategies, with its
// provenance; any other (face, edge) of the class gets it by permuting the forces
// (locomotion/symmetry.h). Stored as JSON, reusable across plans.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "formfind/equilibrium.h"
#include "formfind/structure.h"
#include "locomotion/face_graph.h"
#include "locomotion/symmetry.h"
#include "search/strategy_registry.h"
#include "step/step_check.h"

namespace tensegrity::locomotion {

struct StepLibraryOptions {
  // Registered strategy names (search/strategy_registry.h) tried on every class; the best
  // verified score wins, ties to the earlier strategy.
  std::vector<std::string> strategies = {"evolution", "cmaes"};
  StrategyConfig config;       // the strategies' options (evolution: the paper's 20 x 100)
  int max_evaluations = 2000;  // equilibrium solves per strategy per class, >= 1
  std::uint64_t seed = 1;     // every strategy's seed
  int threads = 1;            // >= 1; results do not depend on it
  double force_min = 0.0;     // N (Table 1)
  double force_max = 45.0;    // N (Table 1)
  // A step stands on its face when every other node is at least this far above the face's plane
  // on the re-solved shape, m; NaN: the largest rod radius (an end cap would touch otherwise).
  // Standing steps win over any step that does not stand, whatever the scores.
  double min_node_height = std::numeric_limits<double>::quiet_NaN();
  // Check every winner with the executable-step checks (step/step_check.h): standing, the ramp
  // from the state the previous step leaves (zero actuation: a plan's step relaxes to it after
  // its lift-off, simulate/plan_simulation.h), the tipping point and the landing predicted from
  // its shape, robustness over `robustness`'s box.
  bool check_steps = true;
  RobustnessOptions robustness{.actuator_error = 1.0, .samples = 16};
  bool IsValid(std::string* why) const;
};

// One tried strategy's outcome for a class.
struct StepAttempt {
  std::string strategy;
  std::string termination;  // SearchTermination name
  int evaluations = 0;
  double score = std::numeric_limits<double>::quiet_NaN();  // verified score, m; NaN: none found
  double min_node_height = std::numeric_limits<double>::quiet_NaN();  // m, as in StepEntry
};

struct StepEntry {
  int transition_class = -1;  // index into TransitionClasses()
  int face = -1, edge = -1;   // the representative hull face and edge the forces are for
  int landing_face = -1;      // the hull face across the edge (the face graph's roll)
  bool from_closed = false, to_closed = false;
  bool found = false;         // some strategy found a valid step
  Eigen::VectorXd forces;     // N, one per cable of the structure (empty when not found)
  // The signed distance of the CoM to the edge on the re-solved shape (HullSignedEdgeDistance),
  // m; negative: it tips over that edge. NaN when not found.
  double score = std::numeric_limits<double>::quiet_NaN();
  // Smallest height of the other nodes above the support face's plane on the re-solved shape,
  // m (> 0: the face is still a hull face it can stand on).
  double min_node_height = std::numeric_limits<double>::quiet_NaN();
  bool standing = false;      // min_node_height >= the options' min_node_height
  std::string strategy;       // the winning strategy
  std::uint64_t seed = 0;
  int budget = 0;             // max_evaluations per strategy
  std::vector<StepAttempt> attempts;
  // The executable-step checks of the winner (options.check_steps; on the search structure of
  // the class: open faces with their zero-stiffness auxiliary cables). Empty: not checked.
  std::optional<StepReport> check;
  // The landing predicted from the tipping-point shape (check->landing) is on landing_face, and
  // the smallest signed distance (m) of the CoM to that face's edges on the landed tipping shape
  // (< 0: with the forces held at the tipping point it rolls on over that edge). NaN: no landing.
  bool landing_as_graph = false;
  double landing_com_margin = std::numeric_limits<double>::quiet_NaN();
};

struct StepLibrary {
  std::string model;     // the model spec it was built for
  std::string solver;    // equilibrium solver name
  std::vector<StepEntry> steps;  // one per transition class, in class order
  double build_time_s = std::numeric_limits<double>::quiet_NaN();
};

// Builds the library: one search per (class, strategy) with the objective restricted to the
// class's representative (face, edge). Closed faces use SearchProblem::objective directly; an
// open face is made a closed face of an auxiliary structure by adding a cable of zero stiffness
// and zero actuation on each member-less edge (it carries no force, so every equilibrium is the
// original one), and the search runs on that. Every winner is re-solved on the original structure
// and its score taken there. Throws std::invalid_argument for invalid options or an unknown
// strategy.
StepLibrary BuildStepLibrary(const Structure& structure,
                             std::shared_ptr<const EquilibriumSolver> solver,
                             const std::string& solver_name, const std::string& model,
                             const FaceGraph& graph, const std::vector<TransitionClass>& classes,
                             const StepLibraryOptions& options);

// The forces for (face, edge) of any class member: the class's step mapped by the symmetry that
// takes the representative there. Throws std::invalid_argument when (face, edge) is in no class
// or the class has no step.
Eigen::VectorXd StepForces(const StepLibrary& library, const SymmetryGroup& group,
                           const std::vector<TransitionClass>& classes, int face, int edge);

nlohmann::json ToJson(const StepLibrary& library);
// Throws std::invalid_argument naming the field when the document is not a step library for a
// structure with `num_cables` cables and `num_classes` classes.
StepLibrary StepLibraryFromJson(const nlohmann::json& document, int num_cables, int num_classes);

}  // namespace tensegrity::locomotion
