#include "locomotion/step_library.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "formfind/evaluation.h"
#include "search/problem.h"

namespace tensegrity::locomotion {

bool StepLibraryOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& message) {
    if (why) *why = "step library: " + message;
    return false;
  };
  if (strategies.empty()) return fail("strategies is empty; must name at least one strategy");
  if (max_evaluations < 1) {
    return fail("max_evaluations = " + std::to_string(max_evaluations) + "; must be >= 1");
  }
  if (threads < 1) return fail("threads = " + std::to_string(threads) + "; must be >= 1");
  if (!std::isnan(min_node_height) && !std::isfinite(min_node_height)) {
    return fail("min_node_height = " + std::to_string(min_node_height) + " m; must be finite or NaN");
  }
  std::string robustness_why;
  if (check_steps && !robustness.IsValid(&robustness_why)) return fail(robustness_why);
  if (!std::isfinite(force_min) || !std::isfinite(force_max) || !(force_min <= force_max) ||
      force_min < 0) {
    return fail("force range [" + std::to_string(force_min) + ", " + std::to_string(force_max) +
                "] N; must be finite with 0 <= force_min <= force_max");
  }
  return true;
}

namespace {

// The search structure and objective for (face, edge): the original one for a closed face; for
// an open face, the original plus zero-stiffness cables on its member-less edges.
struct Subproblem {
  std::shared_ptr<const Structure> structure;
  int closed_face = -1;
  int closed_edge = -1;
};

Subproblem MakeSubproblem(const Structure& structure, const FaceGraph& graph, int face, int edge) {
  const HullFace& f = graph.faces[face];
  Subproblem sub;
  if (f.closed) {
    sub.structure = std::make_shared<const Structure>(structure);
  } else {
    std::vector<Cable> cables = structure.cables();
    for (int e = 0; e < 3; ++e) {
      if (f.cables[e] >= 0) continue;
      const int a = f.nodes[e], b = f.nodes[(e + 1) % 3];
      cables.push_back(Cable{.node_a = a,
                             .node_b = b,
                             .rest_length = (graph.shape.col(a) - graph.shape.col(b)).norm(),
                             .stiffness = 0.0});
    }
    sub.structure = std::make_shared<const Structure>(structure.node_names(),
                                                      structure.initial_positions(),
                                                      structure.rods(), cables);
  }
  const auto& closed = sub.structure->closed_faces();
  const int a = f.nodes[edge], b = f.nodes[(edge + 1) % 3];
  for (std::size_t c = 0; c < closed.size(); ++c) {
    std::array<int, 3> n = closed[c].nodes;
    int hits = 0;
    for (int k : n) hits += (k == f.nodes[0] || k == f.nodes[1] || k == f.nodes[2]) ? 1 : 0;
    if (hits != 3) continue;
    sub.closed_face = static_cast<int>(c);
    for (int k = 0; k < 3; ++k) {
      const int p = n[k], q = n[(k + 1) % 3];
      if ((p == a && q == b) || (p == b && q == a)) sub.closed_edge = k;
    }
  }
  if (sub.closed_face < 0 || sub.closed_edge < 0) {
    throw std::logic_error("step library: hull face is not a closed face of the search structure");
  }
  return sub;
}

// The executable-step checks of `entry`'s forces on the class's search structure, and the
// landing predicted from the tipping-point shape against the face graph.
void CheckEntry(const Structure& structure, const EquilibriumSolver& solver, const FaceGraph& graph,
                const Subproblem& sub, const StepLibraryOptions& options, StepEntry* entry) {
  const EquilibriumResult eq = solver.Solve(structure, entry->forces);
  if (!eq.converged()) return;
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(sub.structure->num_cables());
  forces.head(structure.num_cables()) = entry->forces;
  StepCheckOptions check;
  check.evaluation.support_face = sub.closed_face;
  check.evaluation.target_edge = sub.closed_edge;
  check.min_node_height = options.min_node_height;
  check.robustness = options.robustness;
  check.robustness.force_min = options.force_min;
  check.robustness.seed = options.seed;
  check.robustness.threads = options.threads;
  entry->check = CheckStep(*sub.structure, forces, eq.positions, check);
  if (!entry->check->landing) return;
  const LandingPrediction& landing = *entry->check->landing;
  const int landed = graph.FindFace(landing.landing_nodes);
  entry->landing_as_graph = landed == entry->landing_face;
  if (landed < 0) return;
  const Eigen::Vector3d com = CenterOfMass(structure, landing.landed_positions);
  double margin = std::numeric_limits<double>::infinity();
  for (int e = 0; e < 3; ++e) {
    margin = std::min(margin, HullSignedEdgeDistance(graph, landed, e, landing.landed_positions, com));
  }
  entry->landing_com_margin = margin;
}

}  // namespace

StepLibrary BuildStepLibrary(const Structure& structure,
                             std::shared_ptr<const EquilibriumSolver> solver,
                             const std::string& solver_name, const std::string& model,
                             const FaceGraph& graph, const std::vector<TransitionClass>& classes,
                             const StepLibraryOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (!solver) throw std::invalid_argument("step library: solver is null; must be a solver");
  std::vector<std::unique_ptr<Strategy>> strategies;
  for (const std::string& name : options.strategies) {
    strategies.push_back(MakeStrategy(name, options.config));
  }
  double min_height = options.min_node_height;
  if (std::isnan(min_height)) {
    min_height = 0.0;
    for (const Rod& rod : structure.rods()) min_height = std::max(min_height, rod.radius);
  }
  const auto start = std::chrono::steady_clock::now();
  StepLibrary library;
  library.model = model;
  library.solver = solver_name;
  for (std::size_t k = 0; k < classes.size(); ++k) {
    const TransitionClass& cls = classes[k];
    StepEntry entry;
    entry.transition_class = static_cast<int>(k);
    entry.face = cls.face;
    entry.edge = cls.edge;
    entry.landing_face = graph.faces[cls.face].neighbors[cls.edge];
    entry.from_closed = cls.from_closed;
    entry.to_closed = cls.to_closed;
    entry.seed = options.seed;
    entry.budget = options.max_evaluations;
    const Subproblem sub = MakeSubproblem(structure, graph, cls.face, cls.edge);
    SearchProblem problem;
    problem.structure = sub.structure;
    problem.solver = solver;
    for (int c = 0; c < structure.num_cables(); ++c) problem.actuated_cables.push_back(c);
    problem.fixed_force = 0.0;  // the auxiliary zero-stiffness cables carry nothing
    problem.force_min = options.force_min;
    problem.force_max = options.force_max;
    problem.objective.support_face = sub.closed_face;
    problem.objective.target_edge = sub.closed_edge;
    RunOptions run;
    run.seed = options.seed;
    run.threads = options.threads;
    run.max_evaluations = options.max_evaluations;
    for (std::size_t s = 0; s < strategies.size(); ++s) {
      const SearchResult result = strategies[s]->Run(problem, run);
      StepAttempt attempt{.strategy = options.strategies[s],
                          .termination = ToString(result.termination),
                          .evaluations = result.evaluations};
      if (result.found()) {
        // Verify on the original structure.
        const Eigen::VectorXd forces = problem.FullActuation(result.best.forces).head(structure.num_cables());
        const EquilibriumResult eq = solver->Solve(structure, forces);
        if (eq.converged()) {
          const Eigen::Vector3d com = CenterOfMass(structure, eq.positions);
          attempt.score = HullSignedEdgeDistance(graph, cls.face, cls.edge, eq.positions, com);
          const auto& n = graph.faces[cls.face].nodes;
          const Eigen::Vector3d a = eq.positions.col(n[0]);
          Eigen::Vector3d normal =
              (eq.positions.col(n[1]) - a).cross(eq.positions.col(n[2]) - a).normalized();
          if (normal.dot(com - a) < 0) normal = -normal;
          double lowest = std::numeric_limits<double>::infinity();
          for (int i = 0; i < structure.num_nodes(); ++i) {
            if (i == n[0] || i == n[1] || i == n[2]) continue;
            lowest = std::min(lowest, normal.dot(eq.positions.col(i) - a));
          }
          attempt.min_node_height = lowest;
          const bool standing = lowest >= min_height;
          // Standing beats not standing; then the lower score; ties keep the earlier strategy.
          if (!entry.found || (standing && !entry.standing) ||
              (standing == entry.standing && attempt.score < entry.score)) {
            entry.found = true;
            entry.forces = forces;
            entry.score = attempt.score;
            entry.strategy = attempt.strategy;
            entry.min_node_height = lowest;
            entry.standing = standing;
          }
        }
      }
      entry.attempts.push_back(attempt);
    }
    if (options.check_steps && entry.found) CheckEntry(structure, *solver, graph, sub, options, &entry);
    library.steps.push_back(std::move(entry));
  }
  library.build_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return library;
}

Eigen::VectorXd StepForces(const StepLibrary& library, const SymmetryGroup& group,
                           const std::vector<TransitionClass>& classes, int face, int edge) {
  const int k = ClassOf(classes, face, edge);
  if (k < 0 || k >= static_cast<int>(library.steps.size())) {
    throw std::invalid_argument("step forces: (face " + std::to_string(face) + ", edge " +
                                std::to_string(edge) + ") is in no class of the library");
  }
  const StepEntry& entry = library.steps[k];
  if (!entry.found) {
    throw std::invalid_argument("step forces: class " + std::to_string(k) +
                                " has no step in the library");
  }
  const TransitionClass& cls = classes[k];
  for (std::size_t m = 0; m < cls.members.size(); ++m) {
    if (cls.members[m][0] == face && cls.members[m][1] == edge) {
      return MapForces(group.elements[cls.element[m]], entry.forces);
    }
  }
  throw std::logic_error("step forces: class membership inconsistent");
}

namespace {
nlohmann::json Number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
double NumberFrom(const nlohmann::json& v) {
  return v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN();
}
}  // namespace

namespace {
nlohmann::json CheckJson(const StepReport& r, const StepEntry& s) {
  nlohmann::json landing = nullptr;
  if (r.landing) {
    const LandingPrediction& l = *r.landing;
    landing = {{"tipping_edge", l.tipping_edge},
               {"landing_nodes", l.landing_nodes},
               {"as_face_graph", s.landing_as_graph},
               {"rotation_angle_rad", Number(l.rotation_angle)},
               {"com_ground_displacement", {Number(l.com_ground_displacement.x()),
                                            Number(l.com_ground_displacement.y())}},
               {"landed_com_margin_m", Number(s.landing_com_margin)}};
  }
  return {{"start", "zero actuation (the state each step of a plan starts from after the "
                    "previous one relaxed)"},
          {"passed", r.passed},
          {"failures", r.failures},
          {"standing", r.standing},
          {"min_node_height_m", Number(r.min_node_height)},
          {"reachable", r.reachable},
          {"snaps", r.snaps},
          {"path_min_stability_margin_n_per_m", Number(r.path_min_stability_margin)},
          {"path_min_rod_gap_m", Number(r.path_min_rod_gap)},
          {"tipping_fraction", Number(r.tipping_fraction)},
          {"tipping_by_snap", r.tipping_by_snap},
          {"robust_bound_m", Number(r.robust_bound)},
          {"robust_samples", r.robust_samples},
          {"robust_p95_m", Number(r.robust_p95)},
          {"robust_same_edge_fraction", Number(r.robust_same_edge_fraction)},
          {"robust_valid_fraction", Number(r.robust_valid_fraction)},
          {"landing", landing}};
}
}  // namespace

nlohmann::json ToJson(const StepLibrary& library) {
  nlohmann::json out;
  out["model"] = library.model;
  out["solver"] = library.solver;
  out["build_time_s"] = Number(library.build_time_s);
  out["steps"] = nlohmann::json::array();
  for (const StepEntry& s : library.steps) {
    nlohmann::json e;
    e["transition_class"] = s.transition_class;
    e["face"] = s.face;
    e["edge"] = s.edge;
    e["landing_face"] = s.landing_face;
    e["from"] = s.from_closed ? "closed" : "open";
    e["to"] = s.to_closed ? "closed" : "open";
    e["found"] = s.found;
    e["forces"] = std::vector<double>(s.forces.data(), s.forces.data() + s.forces.size());
    e["score"] = Number(s.score);
    e["min_node_height"] = Number(s.min_node_height);
    e["standing"] = s.standing;
    e["provenance"] = {{"strategy", s.strategy}, {"seed", s.seed}, {"budget", s.budget},
                       {"solver", library.solver},
                       {"checks", s.check ? CheckJson(*s.check, s) : nlohmann::json(nullptr)}};
    e["attempts"] = nlohmann::json::array();
    for (const StepAttempt& a : s.attempts) {
      e["attempts"].push_back({{"strategy", a.strategy}, {"termination", a.termination},
                               {"evaluations", a.evaluations}, {"score", Number(a.score)},
                               {"min_node_height", Number(a.min_node_height)}});
    }
    out["steps"].push_back(e);
  }
  return out;
}

StepLibrary StepLibraryFromJson(const nlohmann::json& d, int num_cables, int num_classes) {
  auto fail = [](const std::string& m) { throw std::invalid_argument("step library: " + m); };
  if (!d.is_object() || !d.contains("steps") || !d["steps"].is_array()) {
    fail("no array 'steps'; must be a file written by tensegrity step-library");
  }
  StepLibrary library;
  library.model = d.value("model", std::string());
  library.solver = d.value("solver", std::string());
  library.build_time_s = d.contains("build_time_s") ? NumberFrom(d["build_time_s"]) : NAN;
  if (static_cast<int>(d["steps"].size()) != num_classes) {
    fail("'steps' has " + std::to_string(d["steps"].size()) + " entries; the model has " +
         std::to_string(num_classes) + " transition classes");
  }
  for (std::size_t k = 0; k < d["steps"].size(); ++k) {
    const nlohmann::json& e = d["steps"][k];
    const std::string where = "steps[" + std::to_string(k) + "]";
    StepEntry s;
    try {
      s.transition_class = e.at("transition_class").get<int>();
      s.face = e.at("face").get<int>();
      s.edge = e.at("edge").get<int>();
      s.landing_face = e.at("landing_face").get<int>();
      s.from_closed = e.at("from").get<std::string>() == "closed";
      s.to_closed = e.at("to").get<std::string>() == "closed";
      s.found = e.at("found").get<bool>();
      const std::vector<double> f = e.at("forces").get<std::vector<double>>();
      s.forces = Eigen::Map<const Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size()));
      s.score = NumberFrom(e.at("score"));
      s.min_node_height = NumberFrom(e.at("min_node_height"));
      s.standing = e.at("standing").get<bool>();
      s.strategy = e.at("provenance").at("strategy").get<std::string>();
      s.seed = e.at("provenance").at("seed").get<std::uint64_t>();
      s.budget = e.at("provenance").at("budget").get<int>();
    } catch (const nlohmann::json::exception& ex) {
      fail(where + ": " + ex.what());
    }
    if (s.transition_class != static_cast<int>(k)) {
      fail(where + ".transition_class = " + std::to_string(s.transition_class) + "; must be " +
           std::to_string(k));
    }
    if (s.found && s.forces.size() != num_cables) {
      fail(where + ".forces has " + std::to_string(s.forces.size()) + " entries; must be " +
           std::to_string(num_cables));
    }
    for (Eigen::Index c = 0; c < s.forces.size(); ++c) {
      if (!std::isfinite(s.forces(c))) fail(where + ".forces[" + std::to_string(c) + "] is not finite");
    }
    library.steps.push_back(std::move(s));
  }
  return library;
}

}  // namespace tensegrity::locomotion
