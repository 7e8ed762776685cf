// Which prediction holds (issue 11 item 7): over rod mass and cable stiffness, for paper-style steps
// and strategies' answers, the fraction whose simulated step (MuJoCo, simulate/step_simulation.h)
// matches (a) the weightless score's prediction (tips iff score < 0, over its edge), (b) the
// gravity-aware score's (the grounded statics under the simulation's gravity and masses; a grounded
// solve that does not converge counts as a miss), (c) the landing prediction (rests on the
// triangle of the rigid roll, or on the support face when it does not tip; also: touches down on
// it first), (c') the momentum-aware landing (rests on the triangle of PredictMomentumLanding: the
// rigid fall, inelastic impacts, rolling on while the energy clears the barrier; the rigid model,
// impact_energy_retention 1, unless --retention; VerifyStepDynamics' landing_holds and rest
// triangle) and (d) the viability prediction (stands at rest iff CheckViability on the
// momentum-aware rest triangle says viable), all from simulate/step_verification.h (VerifyStepDynamics). Fractions are over the steps whose
// simulation is valid and whose start settled on its face (a robot too soft for its weight does
// not: counted as start_not_at_rest).
//
// Steps, on the six-strut ball (Table 1 but for the stiffness), each from zero actuation on the
// face of its weightless score:
//   paper    tests/data/simulate/paper_forces.json (the paper experiment's best, −0.035 m at 450 N/m)
//   tipping  tests/data/simulate/tipping_forces.json
//   <name>   the answer of each --strategies entry, searched on the weightless ball at that
//            stiffness (rod clearance on, step checks on, --budget solves, seed 1)
// Writes DIR/prediction_study.csv (one row per stiffness × step × mass) and
// DIR/prediction_study.json (the fractions per stiffness × mass, over the valid simulations);
// scripts/prediction_study_figure.py draws them. Fails (exit 1) when a simulation is unstable (a
// MuJoCo warning or a non-finite state); exit 2 for bad flags or a step whose weightless
// equilibrium does not converge.
//
// Usage: prediction_study [--masses 0.02,0.1,0.3,0.5,1,2] [--stiffness 225,450,900]
//          [--strategies evolution,cmaes,nlopt:LN_COBYLA] [--budget 300] [--ramp-time 2]
//          [--retention 1] [--out DIR]
// Smoke run (CTest): prediction_study --masses 0.3 --stiffness 450 --strategies none --ramp-time 0.5
//
// Built without MuJoCo this program says how to enable it and exits with 77 (CTest: skipped).

#ifndef TENSEGRITY_WITH_MUJOCO

#include <cstdio>

int main() {
  std::fprintf(stderr,
               "prediction_study: MuJoCo not found at configure time: apt-get install "
               "libmujoco-dev, then reconfigure with -DTENSEGRITY_WITH_MUJOCO=ON\n");
  return 77;
}

#else  // TENSEGRITY_WITH_MUJOCO

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formfind/dynamic_relaxation.h"
#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/structure.h"
#include "optim/equilibrium_solvers.h"
#include "search/strategy_registry.h"
#include "simulate/step_verification.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

struct Args {
  std::vector<double> masses{0.02, 0.1, 0.3, 0.5, 1.0, 2.0};
  std::vector<double> stiffness{225.0, 450.0, 900.0};
  std::vector<std::string> strategies{"evolution", "cmaes", "nlopt:LN_COBYLA"};
  int budget = 300;
  double ramp_time = 2.0;
  double retention = 1.0;  // impact_energy_retention of the momentum prediction
  std::string out = "prediction_study";
};

std::vector<std::string> Split(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream stream(text);
  for (std::string item; std::getline(stream, item, ',');) items.push_back(item);
  return items;
}

std::vector<double> Numbers(const std::string& flag, const std::string& text) {
  std::vector<double> values;
  for (const std::string& item : Split(text)) {
    std::size_t used = 0;
    const double v = std::stod(item, &used);
    if (used != item.size() || !(v > 0) || !std::isfinite(v)) {
      throw std::invalid_argument(flag + " '" + text + "': item '" + item + "' must be a finite number > 0");
    }
    values.push_back(v);
  }
  if (values.empty()) throw std::invalid_argument(flag + ": needs at least one value");
  return values;
}

Args ParseArgs(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(flag + ": needs a value");
      return argv[++i];
    };
    if (flag == "--masses") {
      args.masses = Numbers(flag, value());
    } else if (flag == "--stiffness") {
      args.stiffness = Numbers(flag, value());
    } else if (flag == "--strategies") {
      const std::string v = value();
      args.strategies = v == "none" ? std::vector<std::string>{} : Split(v);
    } else if (flag == "--budget") {
      args.budget = std::stoi(value());
      if (args.budget < 1) throw std::invalid_argument("--budget: must be >= 1");
    } else if (flag == "--ramp-time") {
      args.ramp_time = Numbers(flag, value()).front();
    } else if (flag == "--retention") {
      args.retention = Numbers(flag, value()).front();
      if (args.retention > 1) throw std::invalid_argument("--retention: must be in (0, 1]");
    } else if (flag == "--out") {
      args.out = value();
    } else {
      throw std::invalid_argument("unknown flag '" + flag + "'");
    }
  }
  return args;
}

struct Step {
  std::string name;
  Eigen::VectorXd forces;
  Positions positions;  // its weightless equilibrium
  int face = -1;        // of its weightless score
  double score = std::numeric_limits<double>::quiet_NaN();
};

// The weightless equilibrium (dynamic relaxation from the icosahedron) and its score's face.
Step FromForces(const Structure& ball, const std::string& name, const Eigen::VectorXd& forces) {
  const EquilibriumResult eq = DynamicRelaxation({.time_step = 0.02}).Solve(ball, forces);
  if (!eq.converged()) throw std::runtime_error("step '" + name + "': the weightless solve did not converge");
  const Evaluation ev = Evaluate(ball, eq.positions);
  return {name, forces, eq.positions, ev.face, ev.score};
}

// A strategy's answer on the weightless ball (rod clearance and step checks on, seed 1).
bool SearchAnswer(const std::shared_ptr<const Structure>& ball, const std::string& strategy_name,
                  int budget, Step* step) {
  SearchProblem problem;
  problem.structure = ball;
  problem.solver = MakeEquilibriumSolver("dr");
  problem.force_min = 0.0;
  problem.force_max = 45.0;
  problem.validity.check_rod_clearance = true;
  problem.step_checker =
      std::make_shared<const StepChecker>(*ball, StepCheckOptions{.robustness = {.samples = 0}});
  std::string why;
  if (!problem.IsValid(&why)) throw std::invalid_argument(why);
  StrategyConfig config;
  config.evolution.generations = std::max(1, budget / 50);
  config.evolution.samples = 50;
  const SearchResult r = MakeStrategy(strategy_name, config)
                             ->Run(problem, {.seed = 1, .threads = 1, .max_evaluations = budget});
  if (!r.found()) return false;
  *step = {strategy_name, problem.FullActuation(r.best.forces), r.best.equilibrium.positions,
           r.best.evaluation.face, r.best.evaluation.score};
  return true;
}

std::string Nodes(const std::array<int, 3>& t) {
  return std::to_string(t[0]) + "-" + std::to_string(t[1]) + "-" + std::to_string(t[2]);
}

std::string Num(double v) {
  if (!std::isfinite(v)) return "nan";
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

int Main(int argc, char** argv) {
  const Args args = ParseArgs(argc, argv);
  std::filesystem::create_directories(args.out);
  std::ofstream csv(args.out + "/prediction_study.csv");
  csv << "stiffness_n_per_m,rod_mass_kg,step,face,weightless_score_m,gravity_score_m,"
         "gravity_folds,predicted_tips,predicted_rest,viable,sim_valid,sim_tipped,sim_edge,sim_rest,"
         "standing_at_rest,weightless_holds,gravity_holds,landing_holds,touchdown_holds,viability_holds,"
         "momentum_rest,momentum_faces_passed,momentum_landing_holds,termination,wall_s\n";
  nlohmann::json cells = nlohmann::json::array();
  const std::string data = TENSEGRITY_TEST_DATA_DIR;
  int unstable = 0;
  // Over the whole grid: valid simulations, landing and momentum hits (all, and the steps
  // predicted to tip).
  int all_valid = 0, all_landing = 0, all_momentum = 0;
  int all_tips = 0, all_tips_landing = 0, all_tips_momentum = 0;
  std::printf("%9s %7s %6s %10s %10s %10s %10s %10s %10s %10s %10s\n", "k_N/m", "mass", "steps",
              "weightless", "gravity", "landing", "momentum", "touchdown", "viability", "no_start",
              "unstable");
  // (also per cell in the JSON: gravity_computed, gravity_folds)
  for (double k : args.stiffness) {
    const auto weightless = std::make_shared<const Structure>(SixStrutBall({.stiffness = k}));
    std::vector<Step> steps;
    for (const std::string name : {"paper", "tipping"}) {
      steps.push_back(FromForces(*weightless, name,
                                 LoadForcesJson(data + "/simulate/" + name + "_forces.json",
                                                weightless->num_cables())));
    }
    for (const std::string& strategy : args.strategies) {
      Step step;
      if (SearchAnswer(weightless, strategy, args.budget, &step)) {
        steps.push_back(step);
      } else {
        std::fprintf(stderr, "k %g: %s found no valid answer in %d solves\n", k, strategy.c_str(),
                     args.budget);
      }
    }
    for (double mass : args.masses) {
      const Structure ball = SixStrutBall({.stiffness = k, .rod_mass = mass});
      int valid = 0, weightless_holds = 0, gravity_holds = 0, landing_holds = 0, viability_holds = 0;
      int momentum_holds = 0, tipped_steps = 0, tipped_landing = 0, tipped_momentum = 0;
      int touchdown_holds = 0, gravity_computed = 0, gravity_folds = 0, cell_unstable = 0, no_start = 0;
      for (const Step& step : steps) {
        DynamicsVerificationOptions options;
        options.simulation.ramp_time = args.ramp_time;
        options.simulation.time_limit = args.ramp_time + 28.0;
        options.step_positions = step.positions;
        options.momentum.impact_energy_retention = args.retention;
        const Eigen::VectorXd zero = Eigen::VectorXd::Zero(ball.num_cables());
        const DynamicsVerification v = VerifyStepDynamics(ball, zero, step.forces, step.face, options);
        const DynamicsPrediction& p = v.prediction;
        const StepSimulationResult& s = v.simulation;
        if (v.simulation_valid) {
          ++valid;
          weightless_holds += v.weightless_holds;
          gravity_holds += v.gravity_holds;
          landing_holds += v.quasi_static_landing_holds;
          momentum_holds += v.momentum_landing_holds;
          if (p.edge[0] >= 0) {  // predicted to tip: where the two landing predictions differ
            ++tipped_steps;
            tipped_landing += v.quasi_static_landing_holds;
            tipped_momentum += v.momentum_landing_holds;
          }
          touchdown_holds += v.touchdown_holds;
          viability_holds += v.viability_holds;
          gravity_computed += p.gravity_computed;
          gravity_folds += p.gravity_computed && p.gravity_folds;
        } else {
          (s.termination == StepSimulationTermination::kStartNotAtRest ? no_start : cell_unstable) += 1;
          std::fprintf(stderr, "k %g, %g kg, %s: %s\n", k, mass, step.name.c_str(), s.message.c_str());
        }
        csv << k << "," << mass << "," << step.name << "," << step.face << ","
            << Num(p.weightless_score) << "," << Num(p.gravity_score) << "," << p.gravity_folds << ","
            << (p.edge[0] >= 0) << "," << Nodes(p.quasi_static_rest_nodes) << "," << p.viability.viable << ","
            << v.simulation_valid << "," << s.tipped << ","
            << (s.tipped ? std::to_string(s.tipping_edge[0]) + "-" + std::to_string(s.tipping_edge[1]) : "")
            << "," << Nodes(s.rest_face_nodes) << "," << v.standing_at_rest << ","
            << v.weightless_holds << "," << v.gravity_holds << "," << v.quasi_static_landing_holds << ","
            << v.touchdown_holds << "," << v.viability_holds << "," << Nodes(p.momentum_rest_nodes) << ","
            << (p.momentum_landing ? p.momentum_landing->faces_passed : 0) << "," << v.momentum_landing_holds
            << "," << ToString(s.termination) << ","
            << Num(s.wall_time_s) << "\n";
      }
      unstable += cell_unstable;
      all_valid += valid;
      all_landing += landing_holds;
      all_momentum += momentum_holds;
      all_tips += tipped_steps;
      all_tips_landing += tipped_landing;
      all_tips_momentum += tipped_momentum;
      auto fraction = [&](int n) { return valid > 0 ? static_cast<double>(n) / valid : std::nan(""); };
      std::printf("%9.0f %7.2f %6d %10.2f %10.2f %10.2f %10.2f %10.2f %10.2f %10d %10d\n", k, mass,
                  static_cast<int>(steps.size()), fraction(weightless_holds), fraction(gravity_holds),
                  fraction(landing_holds), fraction(momentum_holds), fraction(touchdown_holds),
                  fraction(viability_holds), no_start, cell_unstable);
      std::fflush(stdout);
      cells.push_back({{"stiffness_n_per_m", k},
                       {"rod_mass_kg", mass},
                       {"steps", steps.size()},
                       {"valid_simulations", valid},
                       {"start_not_at_rest", no_start},
                       {"unstable", cell_unstable},
                       {"gravity_computed", gravity_computed},
                       {"gravity_folds", gravity_folds},
                       {"touchdown", fraction(touchdown_holds)},
                       {"weightless", fraction(weightless_holds)},
                       {"gravity", fraction(gravity_holds)},
                       {"landing", fraction(landing_holds)},
                       {"momentum_landing", fraction(momentum_holds)},
                       {"predicted_tips", tipped_steps},
                       {"landing_when_tipping", tipped_landing},
                       {"momentum_landing_when_tipping", tipped_momentum},
                       {"viability", fraction(viability_holds)}});
    }
  }
  std::printf("all cells: %d valid simulations, landing %d (%.2f), momentum landing %d (%.2f); of the %d "
              "predicted to tip: landing %d, momentum landing %d\n",
              all_valid, all_landing, all_valid ? static_cast<double>(all_landing) / all_valid : std::nan(""),
              all_momentum, all_valid ? static_cast<double>(all_momentum) / all_valid : std::nan(""), all_tips,
              all_tips_landing, all_tips_momentum);
  nlohmann::json document = {{"ramp_time_s", args.ramp_time},
                             {"budget", args.budget},
                             {"impact_energy_retention", args.retention},
                             {"strategies", args.strategies},
                             {"totals",
                              {{"valid_simulations", all_valid},
                               {"landing_holds", all_landing},
                               {"momentum_landing_holds", all_momentum},
                               {"predicted_tips", all_tips},
                               {"landing_holds_when_tipping", all_tips_landing},
                               {"momentum_landing_holds_when_tipping", all_tips_momentum}}},
                             {"cells", cells}};
  std::ofstream(args.out + "/prediction_study.json") << document.dump(1) << "\n";
  std::printf("wrote %s/prediction_study.csv and prediction_study.json\n", args.out.c_str());
  if (unstable > 0) {
    std::fprintf(stderr, "prediction_study: %d simulation(s) unstable\n", unstable);
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  try {
    return tensegrity::Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prediction_study: %s\n", e.what());
    return 2;
  }
}

#endif  // TENSEGRITY_WITH_MUJOCO
