// The cost of the step checks (src/step) on the six-strut ball: the reachability check (the ramp
// from the expanded octahedron by path following, with the tipping point and the margins along
// it) and the sampled robustness check (each sample re-solved along the ramp), against a baseline
// measured in the same run (thread CPU time): one Newton solve of the same forces from the
// icosahedron. Every timed check is first verified: the ramp must end on the solver's equilibrium
// for the smooth steps and the robust score at zero error must equal the nominal one.
//
// Usage: step_benchmark [--repeats N] [--samples S] [--actuator-error D] [--forces FILE ...]
//                       [--fine-reference [--fine-factor F] [--fine-candidate G ...]]
//                       [--growth [--ntrt FILE ...] [--ntrt-length-scale M]] [--flag-matrix]
//                       [--grounded]
//   --fine-reference: also follow every sample's ramp refined F times (default 100;
//   FineSampleRamp) and F/10 times, and print how many samples the plain and the warm-started
//   ramps (and the F/10 one, and each candidate refinement G) get other flags or scores (beyond
//   1e-6 m) for than the refined one, with the samples where the plain or the warm-started ramp
//   differs; stops the run when a warm-started ramp differs from the refined one on a sample where
//   the plain ramp does not. Runs before the check that the warm-started samples agree with the
//   plain ones (which stops the run).
//   --flag-matrix: also the samples' plain ramps and ramps refined 10, 30, 100, 300 times, and
//   for each pair how many samples get another smooth or valid flag (FlagMatrix).
//   --forces FILE: a forces or search-result file (several allowed); without it, the built-in
//   steps below. Prints one line per step and the timing table (one thread, CPU time).
//   --grounded: instead, the checks under gravity (GroundedStudy), with --flag-matrix the
//   samples' plain ramps against ramps refined 10 and 30 times.
//   --growth: instead, both checks (robustness warm-started and plain) against structure size:
//   the ball, prism towers of 3 and 4 struts with 1-4 stages, and the NTRT files given.
// CI smoke run: step_benchmark --repeats 2 --samples 10
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <iostream>
#include <string>
#include <vector>

#include "bench_util.h"
#include "formfind/model_json.h"
#include "formfind/ntrt_yaml.h"
#include "formfind/structure.h"
#include "formfind/tower.h"
#include "optim/newton_solver.h"
#include "step/step_check.h"

namespace tensegrity {
namespace {

// CPU time of this thread: the machine may be shared, and every check here runs on one thread.
struct Clock {
  using time_point = double;
  static double now() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
};

double Seconds(double t0) { return Clock::now() - t0; }

using bench::Median;

// Built-in steps: the best forces of searches on main (the examples).
std::vector<std::pair<std::string, Eigen::VectorXd>> BuiltInSteps() {
  std::vector<std::pair<std::string, Eigen::VectorXd>> steps;
  Eigen::VectorXd f(24);
  // the paper's evolution, 20 x 100, seed 1
  f << 0.0, 41.97027014509158, 44.47968212636539, 0.5856644854399828, 33.81130854554618, 0.0,
      42.97039073163127, 37.63929349139637, 0.0, 0.0, 45.0, 45.0, 45.0, 0.0, 0.0, 1.425169156876911,
      45.0, 0.9177707617832898, 32.879473511950394, 21.82292131535924, 0.0, 19.421653990219873,
      8.688977898348051, 45.0;
  steps.emplace_back("evolution seed 1 (-0.035 m)", f);
  // nlopt:LN_COBYLA, 300 solves, seed 9
  f << 0.49740756280830384, 44.99999999999969, 21.45316655984873, 1.128196039956495,
      0.7223479316804507, 25.520665551900926, 45.0, 0.7469680597160109, 44.973566602571765,
      41.32233996770923, 37.79713518571088, 44.99999999999997, 44.99999999999995,
      1.6127724156156376e-13, 9.492406860545088e-14, 0.25730179705080497, 45.0,
      1.2288439447936397e-13, 6.544622030851667e-15, 3.3938712611656467e-15, 44.99999999999997,
      8.424843718671163e-15, 2.3520961531318252e-14, 45.0;
  steps.emplace_back("LN_COBYLA 300 seed 9", f);
  // nlopt:LN_COBYLA, 2000 solves, --rod-radius 0.00635, seed 9: on a fold
  f << 14.187018998507956, 43.3273090041974, 21.78295622452223, 0.13126756621748012,
      0.31016238077822966, 22.64864391487792, 43.84132301884233, 1.1200834534601274,
      0.04999484332263627, 43.624738342920026, 44.98662913042278, 44.50714647676789,
      44.72372461609002, 0.2891845516159571, 3.473710006385125, 0.26243633835432095,
      44.5015373510798, 0.5369876999777351, 0.4531942811141337, 0.4266494689681477,
      44.48098405194136, 2.623910152837066, 0.9114584344136035, 42.96606339894648;
  steps.emplace_back("LN_COBYLA 2000 seed 9", f);
  // nlopt:LD_SLSQP, 2000 solves, seed 3: a node under the support face
  f << 20.644949094008986, 0.0005251450592792694, 43.85580062744933, 30.516703659401177,
      5.988276047630289, 44.99993393820524, 0.015471913419467105, 0.0007583936153845472,
      43.36823800539149, 0.0008469670513649135, 0.0035488498067285626, 21.03162198928244,
      13.516306248679488, 19.9630335335107, 4.372060795278278, 43.843429282928405,
      5.003995231784266, 44.95077476301428, 26.78300851105912, 0.031464317877369384,
      0.0007814935630923188, 1.7739053933661535, 16.969325851488005, 0.000599113523180766;
  steps.emplace_back("LD_SLSQP 2000 seed 3", f);
  // nlopt:LD_SLSQP, 2000 solves, seed 11: DR and Newton on two branches
  f << 1.3672362819612164e-09, 44.99999949740481, 44.99999718448811, 42.19658656416091,
      44.999999078804166, 9.268797202940278e-08, 44.99999999872676, 1.326600322671852e-07,
      1.0497612197609715e-07, 4.779563463294396e-06, 1.74479422136308e-05, 2.3837682014772863,
      44.99999999801486, 5.909715456540237e-10, 2.9311890996654942e-06, 30.813916630602705,
      44.994980008336555, 0.014091017504278859, 0.00853388426659531, 2.942754964602387e-10,
      6.366717273805671e-09, 6.561988579303468, 24.038366905885493, 44.99998602551126;
  steps.emplace_back("LD_SLSQP 2000 seed 11", f);
  return steps;
}

// Growth with structure size: both checks on one structure for random forces (uniform in
// [0, force_max] per cable, seed 7) solved by Newton from the structure's initial positions; a
// structure without closed faces, with gravity, or whose solve or checks fail is reported and
// skipped.
void GrowthRow(const std::string& name, const Structure& structure, double force_max, int repeats,
               int samples, double actuator_error) {
  std::printf("%-24s %5d %6d %6d", name.c_str(), structure.num_rods(), structure.num_cables(),
              static_cast<int>(structure.closed_faces().size()));
  if (structure.closed_faces().empty() || structure.mass_model().has_gravity()) {
    std::printf("  skipped: %s\n", structure.closed_faces().empty() ? "no closed faces" : "gravity");
    return;
  }
  std::uint64_t state = 7;
  Eigen::VectorXd forces(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    forces[c] = force_max * static_cast<double>(state >> 11) * 0x1.0p-53;
  }
  try {
    const NewtonSolver newton;
    const EquilibriumResult eq = newton.Solve(structure, forces);
    if (!eq.converged()) {
      std::printf("  skipped: Newton %s\n", eq.message.c_str());
      return;
    }
    const StepChecker reach(structure, {.check_robustness = false});
    RobustnessOptions robustness{.actuator_error = actuator_error, .samples = samples};
    const StepChecker robust(structure, {.check_standing = false,
                                         .check_reachability = false,
                                         .robustness = robustness});
    robustness.warm_start = false;
    const StepChecker plain(structure, {.check_standing = false,
                                        .check_reachability = false,
                                        .robustness = robustness});
    std::vector<double> newton_s, reach_s, robust_s, plain_s;
    StepReport r, rr;
    for (int k = 0; k < repeats; ++k) {
      double t0 = Clock::now();
      newton.Solve(structure, forces);
      newton_s.push_back(Seconds(t0));
      t0 = Clock::now();
      r = reach.Check(forces, eq.positions);
      reach_s.push_back(Seconds(t0));
    }
    for (int k = 0; k < std::max(1, repeats / 10); ++k) {
      double t0 = Clock::now();
      plain.Check(forces, eq.positions);
      plain_s.push_back(Seconds(t0));
      t0 = Clock::now();
      rr = robust.Check(forces, eq.positions);
      robust_s.push_back(Seconds(t0));
    }
    std::printf(" %9.3f %9.3f %9.2f %9.2f %6d %5d %6.2f %s\n", 1e3 * Median(newton_s),
                1e3 * Median(reach_s), 1e3 * Median(robust_s), 1e3 * Median(plain_s), r.path_steps,
                r.snaps, rr.robust_valid_fraction, r.passed ? "passes" : r.Reason().substr(0, 60).c_str());
  } catch (const std::exception& e) {
    std::printf("  skipped: %s\n", e.what());
  }
}

// Differences of one set of samples from a reference set: flags and scores.
struct SampleDisagreement {
  int smooth = 0, valid = 0, same_edge = 0, score = 0;  // samples with another flag / score
  int any = 0;                                          // samples with any of these
  double largest_score_difference = 0;                  // m, over the samples
};

SampleDisagreement Disagreement(const std::vector<RobustSample>& a,
                                const std::vector<RobustSample>& reference, double score_tolerance) {
  SampleDisagreement d;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const bool smooth = a[i].smooth != reference[i].smooth;
    const bool valid = a[i].valid != reference[i].valid;
    const bool edge = a[i].same_edge != reference[i].same_edge;
    const double diff = a[i].score == reference[i].score
                            ? 0.0
                            : std::abs(a[i].score - reference[i].score);  // inf - inf: NaN
    const bool score = !(diff <= score_tolerance);
    if (!std::isnan(diff)) d.largest_score_difference = std::max(d.largest_score_difference, diff);
    d.smooth += smooth;
    d.valid += valid;
    d.same_edge += edge;
    d.score += score;
    d.any += smooth || valid || edge || score;
  }
  return d;
}

std::string Describe(const SampleDisagreement& d) {
  char buffer[200];
  std::snprintf(buffer, sizeof buffer,
                "%d differ (smooth %d, valid %d, same edge %d, score > 1e-6 m %d; largest %.1e m)",
                d.any, d.smooth, d.valid, d.same_edge, d.score, d.largest_score_difference);
  return buffer;
}

std::string Flags(const RobustSample& s) {
  char buffer[128];
  std::snprintf(buffer, sizeof buffer, "%s%s%s %.6f m", s.smooth ? "S" : "s", s.valid ? "V" : "v",
                s.same_edge ? "E" : "e", s.score);
  if (s.max_jump > 0) {
    const std::size_t used = std::strlen(buffer);
    std::snprintf(buffer + used, sizeof buffer - used, " (snap %.2e m at %.6f)", s.max_jump,
                  s.fold_fraction);
  }
  return buffer;
}

// --fine-reference: the samples' plain and warm-started ramps against the same samples' ramps
// refined `factor` times (FineSampleRamp), and the reference's own convergence (refined factor / 10
// times against factor times, and each --fine-candidate factor). Prints the counts and each sample
// the plain or the warm-started ramp gets otherwise: S/s smooth or not, V/v valid or not, E/e same
// edge or not, score.
// Returns false (the run then fails) when a warm-started ramp differs from the refined one on a
// sample where the plain ramp agrees with it.
bool FineReferenceStudy(const StepChecker& robust, const Eigen::VectorXd& forces,
                        const Positions& positions, double factor,
                        const std::vector<double>& candidates) {
  constexpr double kScoreTolerance = 1e-6;
  const std::vector<RobustSample> warm = robust.RobustSamples(forces, positions, true);
  double t0 = Clock::now();
  const std::vector<RobustSample> plain = robust.RobustSamples(forces, positions, false);
  const double plain_s = Seconds(t0);
  t0 = Clock::now();
  const std::vector<RobustSample> fine =
      robust.RobustSamples(forces, positions, FineSampleRamp(robust.options().ramp, factor));
  const double fine_s = Seconds(t0);
  const double coarse_factor = std::max(1.0, factor / 10);
  const std::vector<RobustSample> fine_coarse =
      robust.RobustSamples(forces, positions, FineSampleRamp(robust.options().ramp, coarse_factor));
  std::printf("    fine reference (x%g, %.0f ms; plain %.1f ms): plain %s; warm-started %s; x%g %s\n",
              factor, 1e3 * fine_s, 1e3 * plain_s,
              Describe(Disagreement(plain, fine, kScoreTolerance)).c_str(),
              Describe(Disagreement(warm, fine, kScoreTolerance)).c_str(), coarse_factor,
              Describe(Disagreement(fine_coarse, fine, kScoreTolerance)).c_str());
  for (double candidate : candidates) {
    t0 = Clock::now();
    const std::vector<RobustSample> c =
        robust.RobustSamples(forces, positions, FineSampleRamp(robust.options().ramp, candidate));
    const double c_s = Seconds(t0);
    std::printf("      refined x%g: %.1f ms, %s\n", candidate, 1e3 * c_s,
                Describe(Disagreement(c, fine, kScoreTolerance)).c_str());
  }
  auto differs = [&](const RobustSample& a, const RobustSample& b) {
    return a.smooth != b.smooth || a.valid != b.valid || a.same_edge != b.same_edge ||
           (a.score != b.score && !(std::abs(a.score - b.score) <= kScoreTolerance));
  };
  bool warm_as_good = true;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    if (differs(plain[i], fine[i]) || differs(warm[i], fine[i])) {
      std::printf("      sample %3zu: plain %s, warm %s, fine x%g %s, fine x%g %s\n", i,
                  Flags(plain[i]).c_str(), Flags(warm[i]).c_str(), coarse_factor,
                  Flags(fine_coarse[i]).c_str(), factor, Flags(fine[i]).c_str());
      if (differs(warm[i], fine[i]) && !differs(plain[i], fine[i])) warm_as_good = false;
    }
  }
  return warm_as_good;
}

// --flag-matrix: the samples' plain ramps and the ramps refined 10, 30, 100 and 300 times
// (FineSampleRamp), and for each pair the number of samples whose smooth or valid flag differs
// (the snap test's dependence on the step sequence), with the samples each ramp calls smooth.
void FlagMatrix(const StepChecker& robust, const Eigen::VectorXd& forces,
                const Positions& positions) {
  const std::vector<double> factors = {1, 10, 30, 100, 300};
  std::vector<std::vector<RobustSample>> runs;
  for (double f : factors) {
    runs.push_back(f == 1 ? robust.RobustSamples(forces, positions, false)
                          : robust.RobustSamples(forces, positions,
                                                 FineSampleRamp(robust.options().ramp, f)));
  }
  std::printf("    flag matrix (samples with another smooth or valid flag; diagonal: smooth count)\n");
  std::printf("    %8s", "");
  for (double f : factors) std::printf(" %6s", f == 1 ? "plain" : ("x" + std::to_string(int(f))).c_str());
  std::printf("\n");
  for (std::size_t a = 0; a < runs.size(); ++a) {
    std::printf("    %8s", factors[a] == 1 ? "plain" : ("x" + std::to_string(int(factors[a]))).c_str());
    for (std::size_t b = 0; b < runs.size(); ++b) {
      int n = 0;
      for (std::size_t i = 0; i < runs[a].size(); ++i) {
        n += a == b ? runs[a][i].smooth
                    : (runs[a][i].smooth != runs[b][i].smooth || runs[a][i].valid != runs[b][i].valid);
      }
      std::printf(" %6d", n);
    }
    std::printf("\n");
  }
}

// --grounded: the checks under gravity (FollowGroundedRamp) on face 5 of the ball with rods of
// 0.05, 0.3 and 0.5 kg, for the built-in steps "evolution seed 1" and "LN_COBYLA 2000 seed 9":
// the reachability check and the sampled check (thread CPU time, medians), the nominal ramp's
// verdict, and, with --flag-matrix, the samples' plain ramps against ramps refined 10 and 30 times.
void GroundedStudy(int repeats, int samples, double actuator_error, bool flag_matrix) {
  const std::vector<std::pair<std::string, Eigen::VectorXd>> steps = BuiltInSteps();
  std::printf("%-28s %5s %9s %9s %6s %6s %5s %9s %8s %6s\n", "step", "rod_kg", "reach_ms",
              "robust_ms", "steps", "rej", "snaps", "fold", "jump_m", "valid");
  for (const std::string& name : {std::string("evolution seed 1 (-0.035 m)"),
                                  std::string("LN_COBYLA 2000 seed 9")}) {
    const Eigen::VectorXd* forces = nullptr;
    for (const auto& [n, f] : steps) {
      if (n == name) forces = &f;
    }
    for (double mass : {0.05, 0.3, 0.5}) {
      MassModel masses;
      masses.gravity = Eigen::Vector3d(0, 0, -9.81);
      const Structure ball = SixStrutBall({.rod_mass = mass}).WithMassModel(masses);
      StepCheckOptions options;
      options.evaluation.support_face = 5;
      options.check_robustness = false;
      const StepChecker reach(ball, options);
      options.check_standing = false;
      options.check_reachability = false;
      options.check_robustness = true;
      options.robustness = {.actuator_error = actuator_error, .samples = samples};
      options.robustness.warm_start = false;
      const StepChecker robust(ball, options);
      // The answer: the nominal ramp's end.
      const RampResult path =
          FollowGroundedRamp(ball, reach.start_actuation(), reach.start_positions(), *forces,
                             ClosedFaceNodes(ball, 5), GroundContact::kSliding,
                             options.evaluation, reach.options().ramp);
      std::vector<double> reach_s, robust_s;
      StepReport r, rr;
      for (int k = 0; k < repeats; ++k) {
        const double t0 = Clock::now();
        r = reach.Check(*forces, path.end_positions);
        reach_s.push_back(Seconds(t0));
      }
      for (int k = 0; k < std::max(1, repeats / 10); ++k) {
        const double t0 = Clock::now();
        rr = robust.Check(*forces, path.end_positions);
        robust_s.push_back(Seconds(t0));
      }
      std::printf("%-28s %5.2f %9.3f %9.2f %6d %6d %5d %9.6f %8.4f %6.3f\n", name.c_str(), mass,
                  1e3 * Median(reach_s), 1e3 * Median(robust_s), r.path_steps,
                  r.path_rejected_steps, r.snaps, r.fold_fraction, r.snap_jump,
                  rr.robust_valid_fraction);
      if (flag_matrix && samples > 0) {
        const std::vector<double> factors = {1, 10, 30};
        std::vector<std::vector<RobustSample>> runs;
        for (double f : factors) {
          runs.push_back(f == 1 ? robust.RobustSamples(*forces, path.end_positions, false)
                                : robust.RobustSamples(*forces, path.end_positions,
                                                       FineSampleRamp(robust.options().ramp, f)));
        }
        int smooth[3] = {0, 0, 0}, differ[3] = {0, 0, 0};  // plain-x10, plain-x30, x10-x30
        double fold_spread = 0;
        for (std::size_t i = 0; i < runs[0].size(); ++i) {
          for (int a = 0; a < 3; ++a) smooth[a] += runs[a][i].smooth;
          auto d = [&](int a, int b) {
            return runs[a][i].smooth != runs[b][i].smooth || runs[a][i].valid != runs[b][i].valid;
          };
          differ[0] += d(0, 1);
          differ[1] += d(0, 2);
          differ[2] += d(1, 2);
          if (!runs[0][i].smooth && !runs[2][i].smooth) {
            fold_spread = std::max(fold_spread,
                                   std::abs(runs[0][i].fold_fraction - runs[2][i].fold_fraction));
          }
        }
        std::printf("    flags: smooth plain/x10/x30 %d/%d/%d; differ plain-x10 %d, plain-x30 %d, "
                    "x10-x30 %d; largest fold-fraction difference plain-x30 %.2e\n",
                    smooth[0], smooth[1], smooth[2], differ[0], differ[1], differ[2], fold_spread);
      }
    }
  }
}

int Main(int argc, char** argv) {
  int repeats = 20, samples = 200;
  double actuator_error = 2.0;
  std::vector<std::string> files, ntrt_files;
  bool growth = false, fine_reference = false, flag_matrix = false, grounded = false;
  double ntrt_scale = 1.0, fine_factor = 100.0;
  std::vector<double> fine_candidates;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--fine-reference")
      fine_reference = true;
    else if (arg == "--flag-matrix")
      flag_matrix = true;
    else if (arg == "--fine-candidate")
      fine_candidates.push_back(std::stod(next()));
    else if (arg == "--fine-factor")
      fine_factor = std::stod(next());
    else if (arg == "--repeats")
      repeats = std::stoi(next());
    else if (arg == "--samples")
      samples = std::stoi(next());
    else if (arg == "--actuator-error")
      actuator_error = std::stod(next());
    else if (arg == "--forces")
      files.push_back(next());
    else if (arg == "--growth")
      growth = true;
    else if (arg == "--grounded")
      grounded = true;
    else if (arg == "--ntrt")
      ntrt_files.push_back(next());
    else if (arg == "--ntrt-length-scale")
      ntrt_scale = std::stod(next());
    else
      throw std::invalid_argument("unknown argument " + arg);
  }
  if (repeats < 1 || samples < 0) throw std::invalid_argument("--repeats >= 1, --samples >= 0");
  if (grounded) {
    GroundedStudy(repeats, samples, actuator_error, flag_matrix);
    return 0;
  }
  const Structure ball = SixStrutBall();
  if (growth) {
    std::printf("%-24s %5s %6s %6s %9s %9s %9s %9s %6s %5s %6s %s\n", "structure", "rods", "cables",
                "faces", "newton_ms", "reach_ms", "robust_ms", "plain_ms", "steps", "snaps",
                "valid", "reachability");
    GrowthRow("six-strut ball", ball, 45.0, repeats, samples, actuator_error);
    for (int stages = 1; stages <= 4; ++stages) {
      for (int struts : {3, 4}) {
        GrowthRow("prism tower " + std::to_string(struts) + "x" + std::to_string(stages),
                  PrismTower({.num_stages = stages, .num_struts = struts}), 45.0, repeats, samples,
                  actuator_error);
      }
    }
    for (const std::string& file : ntrt_files) {
      GrowthRow(file.substr(file.find_last_of('/') + 1),
                LoadNtrtYaml(file, {.length_scale = ntrt_scale}), 45.0, repeats, samples,
                actuator_error);
    }
    return 0;
  }
  std::vector<std::pair<std::string, Eigen::VectorXd>> steps;
  for (const std::string& file : files)
    steps.emplace_back(file, LoadForcesJson(file, ball.num_cables()));
  if (steps.empty()) steps = BuiltInSteps();

  const NewtonSolver newton;
  const StepChecker reach(ball, {.check_robustness = false});
  const StepChecker robust(ball,
                           {.check_standing = false,
                            .check_reachability = false,
                            .robustness = {.actuator_error = actuator_error, .samples = samples}});
  // The baseline of the robustness check: every sample an independent plain ramp.
  const StepChecker robust_plain(
      ball, {.check_standing = false,
             .check_reachability = false,
             .robustness = {.actuator_error = actuator_error, .samples = samples,
                            .warm_start = false}});
  const StepChecker zero(ball, {.check_standing = false,
                                .check_reachability = false,
                                .robustness = {.actuator_error = 0.0, .samples = 3}});
  std::printf("%-28s %9s %9s %7s %9s %9s %9s %9s %9s %8s %9s %9s\n", "step", "score_m", "reach_m",
              "tip_at", "slope_m", "margin", "gap_m", "bound_m", "p95_m", "valid", "newton_ms",
              "reach_ms");
  std::vector<double> ratios_reach, ratios_robust, reach_ms_all, robust_ms_all, plain_ms_all;
  for (const auto& [name, forces] : steps) {
    const EquilibriumResult eq = newton.Solve(ball, forces);
    if (!eq.converged()) {
      std::printf("%-28s Newton did not converge: %s\n", name.c_str(), eq.message.c_str());
      continue;
    }
    std::vector<double> newton_s, reach_s, robust_s;
    StepReport r, rr;
    for (int k = 0; k < repeats; ++k) {
      double t0 = Clock::now();
      const EquilibriumResult again = newton.Solve(ball, forces);
      newton_s.push_back(Seconds(t0));
      if (!again.converged()) return 1;
      t0 = Clock::now();
      r = reach.Check(forces, eq.positions);
      reach_s.push_back(Seconds(t0));
    }
    const int robust_repeats = std::max(1, repeats / 10);
    std::vector<double> plain_s;
    StepReport rp;
    for (int k = 0; k < robust_repeats && samples > 0; ++k) {
      double t0 = Clock::now();
      rp = robust_plain.Check(forces, eq.positions);
      plain_s.push_back(Seconds(t0));
      t0 = Clock::now();
      rr = robust.Check(forces, eq.positions);
      robust_s.push_back(Seconds(t0));
    }
    // Before the verification below (it stops the run at a disagreement).
    if (fine_reference && samples > 0 &&
        !FineReferenceStudy(robust, forces, eq.positions, fine_factor, fine_candidates)) {
      std::fprintf(stderr,
                   "%s: a warm-started sample differs from the refined ramp where the plain ramp "
                   "agrees with it\n",
                   name.c_str());
      return 1;
    }
    if (flag_matrix && samples > 0) FlagMatrix(robust, forces, eq.positions);
    // Verification of the warm-started samples: every sample's score within 1e-6 m of its plain
    // ramp's (the refined-ramp criterion; the warm-started samples take other steps than the plain
    // ramps near slack switches and branch ends, and two equilibria each converged to the 1e-8 N
    // residual tolerance agree to about 1e-8 N over the stiffness, ~2e-8 m on the softest sample
    // paths) and the same flags.
    double largest_difference = 0;
    int flag_mismatches = 0;
    int snapping = 0, warm_landed = 0;  // samples whose plain ramp snaps; warm landings taken
    if (samples > 0) {
      const std::vector<RobustSample> warm = robust.RobustSamples(forces, eq.positions, true);
      const std::vector<RobustSample> plain = robust.RobustSamples(forces, eq.positions, false);
      for (std::size_t i = 0; i < warm.size(); ++i) {
        if (warm[i].score != plain[i].score) {
          largest_difference = std::max(largest_difference, std::abs(warm[i].score - plain[i].score));
        }
        flag_mismatches += warm[i].smooth != plain[i].smooth || warm[i].valid != plain[i].valid ||
                           warm[i].same_edge != plain[i].same_edge;
        snapping += !plain[i].smooth && std::isfinite(plain[i].score);
        warm_landed += warm[i].warm_landings > 0;
      }
      if (!(largest_difference <= 1e-6) || flag_mismatches > 0) {
        std::fprintf(stderr,
                     "%s: warm-started samples differ from plain ramps (largest score difference "
                     "%g m, %d samples with other flags)\n",
                     name.c_str(), largest_difference, flag_mismatches);
        return 1;
      }
      if (rr.robust_p95 != rp.robust_p95 && !(std::abs(rr.robust_p95 - rp.robust_p95) <= 1e-6)) {
        std::fprintf(stderr, "%s: robust p95 %g (warm) != %g (plain)\n", name.c_str(),
                     rr.robust_p95, rp.robust_p95);
        return 1;
      }
    }
    // Verification before reporting: a smooth ramp ends on the solver's equilibrium; zero error
    // gives the nominal score.
    if (r.snaps == 0 && r.path_steps > 0 && !(r.branch_distance <= 1e-4)) {
      std::fprintf(stderr, "%s: smooth ramp ends %g m from Newton's answer\n", name.c_str(),
                   r.branch_distance);
      return 1;
    }
    const StepReport z = zero.Check(forces, eq.positions);
    if (r.snaps == 0 && std::abs(z.robust_p95 - z.score) > 1e-7) {
      std::fprintf(stderr, "%s: robust score at zero error %g != nominal %g\n", name.c_str(),
                   z.robust_p95, z.score);
      return 1;
    }
    const double newton_ms = 1e3 * Median(newton_s), reach_ms = 1e3 * Median(reach_s);
    const double robust_ms = 1e3 * Median(robust_s);
    const double plain_ms = samples > 0 ? 1e3 * Median(plain_s) : 0.0;
    std::printf("%-28s %9.4f %9.4f %7.4f %9.4f %9.1f %9.4f %9.4f %9.4f %8.2f %9.3f %9.3f\n",
                name.substr(std::max<int>(0, static_cast<int>(name.size()) - 28)).c_str(), r.score,
                r.reachable_score, r.tipping_fraction, r.tipping_slope, r.path_min_stability_margin,
                r.path_min_rod_gap, rr.robust_bound, rr.robust_p95, rr.robust_valid_fraction,
                newton_ms, reach_ms);
    if (!r.passed) std::printf("    fails: %s\n", r.Reason().c_str());
    std::printf(
        "    path: %d steps (%d rejected), %d corrector iterations, %d snaps (largest %.4f m, fold "
        "at %.4f)"
        "; robust: median %.4f m, worst %.4f m, corner %.4f m, same edge %.2f, "
        "linearisation error %.2g m, %.2f ms for %d samples (plain ramps %.2f ms, %.1f x; "
        "largest sample score difference %.1e m; %d samples snap, %d warm landings)\n",
        r.path_steps, r.path_rejected_steps, r.path_corrector_iterations, r.snaps, r.snap_jump,
        r.fold_fraction, rr.robust_median, rr.robust_worst, rr.robust_corner_score,
        rr.robust_same_edge_fraction, rr.robust_linearisation_error, robust_ms, samples, plain_ms,
        plain_ms / robust_ms, largest_difference, snapping, warm_landed);
    plain_ms_all.push_back(plain_ms);
    ratios_reach.push_back(reach_ms / newton_ms);
    if (samples > 0) ratios_robust.push_back(robust_ms / newton_ms);
    reach_ms_all.push_back(reach_ms);
    if (samples > 0) robust_ms_all.push_back(robust_ms);
  }
  std::printf(
      "\nmedian over steps (one thread, CPU time): reachability %.3f ms (%.1f x one Newton solve), "
      "robustness with %d samples %.2f ms (%.1f x; plain ramps %.2f ms)\n",
      Median(reach_ms_all), Median(ratios_reach), samples, Median(robust_ms_all),
      Median(ratios_robust), Median(plain_ms_all));
  return 0;
}

}  // namespace
}  // namespace tensegrity

int main(int argc, char** argv) {
  return tensegrity::bench::RunMain("step_benchmark", tensegrity::Main, argc, argv);
}
