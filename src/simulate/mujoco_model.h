// A tensegrity as a MuJoCo model (MuJoCo 2.2, Debian libmujoco-dev): each rod a capsule body, the
// cables tension-only forces applied by the program, MuJoCo's warnings caught. Shared by the step
// simulation (step_simulation.h), the MJCF export (mjcf_export.h) and bench/mujoco_benchmark.cc.
//
// The model (MujocoModelXml, generated for any Structure of isolated rods): body "rod<r>" at the
// midpoint of rod r (axes parallel to the world's), a capsule "rod<r>" from end to end (the rod's
// radius; 1e-3 × its length when the radius is 0) carrying the rod's mass (uniform), optional
// point masses at the ends (spheres that do not collide), and sites "node<i>" at the two ends.
// Joints: either one free joint (one damping value for its six degrees of freedom: MuJoCo 2.2's
// free joint has a single damping) or three slide joints and a ball joint, damped separately.
// Cables are not MuJoCo tendons: a 2.2 tendon spring is two-sided (it would push when slack), and
// an actuated cable keeps pulling when slack (docs/architecture.md, "Statics"). Instead a passive-force
// callback (mjcb_passive) applies the tension F^a_c + k_c max(l_c − l0_c, 0) (formfind/statics.h,
// CableTension) between the two end sites at every force evaluation, so it works with every
// integrator, RK4's intermediate stages included.
//
// MuJoCo's callbacks and message handlers are process-wide C function pointers. This module sets
// them once (mjcb_passive, mju_user_warning, mju_user_error) to trampolines that dispatch to the
// model being stepped on the calling thread, so models on different threads do not interfere.
// A MuJoCo warning (bad qpos/qvel/qacc: after one, MuJoCo silently resets the simulation) is
// recorded per thread and reported by Warned(); a MuJoCo error (which must not return into the
// engine) prints its message to stderr and exits the process with status 1.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formfind/structure.h"

// MuJoCo's own type names (mjmodel.h, mjdata.h), declared here so that this header does not need
// MuJoCo's headers.
typedef struct mjModel_ mjModel;
typedef struct mjData_ mjData;

namespace tensegrity {

// MuJoCo's integrators.
enum class MujocoIntegrator {
  kEuler,     // semi-implicit Euler; joint damping integrated implicitly
  kImplicit,  // implicit in all velocity-dependent forces
  kRk4,       // explicit 4th-order Runge-Kutta
};
const char* ToString(MujocoIntegrator integrator);
// Throws std::invalid_argument for a name other than euler, implicit, rk4.
MujocoIntegrator MujocoIntegratorFromString(const std::string& name);

// How each rod body is jointed to the world.
enum class RodJoint {
  kFree,       // one free joint; `translational_damping` on all six degrees of freedom
  kSlideBall,  // three slide joints (translational damping) and a ball joint (rotational damping)
};
const char* ToString(RodJoint joint);

struct MujocoModelOptions {
  // MuJoCo's integrator.
  MujocoIntegrator integrator = MujocoIntegrator::kEuler;
  // Time step, s, > 0.
  double time_step = 0.02;
  // Joint layout of each rod.
  RodJoint joint = RodJoint::kFree;
  // Viscous damping of each rod's translation (kFree: of all six degrees of freedom), per kg of
  // the body's mass: the coefficient is this × the body's mass (N·s/m), 1/s, >= 0. Scaling with
  // the mass keeps light and heavy rods alike (a fixed coefficient makes light rods unstable).
  double translational_damping_rate = 12.0;
  // kSlideBall: viscous damping of each rod's rotation, per kg·m² of the body's largest principal
  // moment of inertia (the coefficient is this × that moment, N·m·s/rad), 1/s, >= 0.
  double rotational_damping_rate = 12.0;
  // Viscous damping inside each taut cable (l > l0), as a fraction of the critical damping
  // 2 sqrt(k_c m) of the cable's stiffness with the reduced mass m of the two bodies it joins,
  // >= 0: the tension becomes F^a + max(k (l − l0) + c l̇, 0) while l > l0. It damps the
  // structure's own vibrations and leaves the equilibria (l̇ = 0) as they are. The force is
  // explicit in the velocity, so c is capped at m / (8 max(time_step, 2 ms)), half the stability
  // bound with four cables on a rod end (whose effective mass is a quarter of the rod's), the
  // same model for every time step up to 2 ms (light rods get less than the asked fraction).
  double cable_damping_ratio = 0.0;
  // Gravity, m/s², finite; zero for the weightless model of the paper.
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();
  // Rod–rod and rod–ground contact; off: no contact at all (the toolkit's statics has none).
  bool contacts = false;
  // A ground plane z = 0 (contacts on).
  bool ground = false;
  // Coulomb friction coefficient between rods and the ground, >= 0 (the ground's geom priority
  // makes it the one used).
  double ground_friction = 1.0;
  // Coulomb friction between rods, >= 0 (1: MuJoCo's default).
  double rod_friction = 1.0;
  // Contact softness, MuJoCo's solref: time constant, s, > 0 (MuJoCo's default 0.02 lets rods
  // pass about 11 mm into each other under the cable forces; stiffer needs a smaller time step,
  // MuJoCo clamps it at 2 × time_step) ...
  double contact_time_constant = 0.02;
  // ... and damping ratio, > 0 (1: critical).
  double contact_damping_ratio = 1.0;
  // Point masses at the nodes (end caps, lumped actuators), kg, one per node, each finite and
  // >= 0; empty: none.
  std::vector<double> node_masses;
  // Constraint solver iterations per step (MuJoCo's Newton solver), >= 1.
  int solver_iterations = 50;
  // Returns false and says why (the field, its value and the rule) when an option is invalid.
  bool IsValid(std::string* why) const;
};

// The MJCF text of `structure` with its nodes at `pose` (3 × #nodes, m; rods at their lengths).
// Cable forces are not in it (MujocoCableModel applies them). Throws std::invalid_argument for
// invalid options or a pose of the wrong shape.
std::string MujocoModelXml(const Structure& structure, const Positions& pose,
                           const MujocoModelOptions& options);

// The cable damping coefficients c (N·s/m, one per cable) of cable_damping_ratio (above).
// Throws std::invalid_argument as MujocoModelXml.
Eigen::VectorXd CableDampingCoefficients(const Structure& structure,
                                         const MujocoModelOptions& options);

// The radius of the capsule a rod is simulated as, m: its radius, or 1/1000 of its length for a
// rod without one.
double CapsuleRadius(const Rod& rod);

// MuJoCo's version ("2.2.2").
std::string MujocoVersion();

// The number formatting of the generated files: shortest round-trip ("%.17g").
std::string MjcfNumber(double v);

// One structure compiled into a MuJoCo model and its data, with the cables applied as forces.
// Not copyable; use on one thread at a time.
class MujocoCableModel {
 public:
  // Compiles MujocoModelXml(structure, pose, options) through an in-memory file. The structure
  // must outlive the model. Throws std::invalid_argument for invalid options or pose, and
  // std::runtime_error with MuJoCo's message if the model does not compile or MuJoCo warns.
  MujocoCableModel(const Structure& structure, const Positions& pose,
                   const MujocoModelOptions& options);
  ~MujocoCableModel();
  MujocoCableModel(const MujocoCableModel&) = delete;
  MujocoCableModel& operator=(const MujocoCableModel&) = delete;

  const std::string& xml() const { return xml_; }
  double compile_time_s() const { return compile_time_s_; }
  const mjModel* model() const { return model_.get(); }
  mjData* data() { return data_.get(); }
  const mjData* data() const { return data_.get(); }
  const MujocoModelOptions& options() const { return options_; }

  // Simulated time, s.
  double time() const;
  // Back to the pose the model was built from, at rest, time 0, warnings cleared.
  void Reset();
  // The actuation forces the cables apply from now on, N, one per cable (formfind/statics.h,
  // ValidateActuation: throws std::invalid_argument otherwise).
  void SetActuation(const Eigen::VectorXd& actuation);
  const Eigen::VectorXd& actuation() const { return actuation_; }

  // MuJoCo's stepping with this model's cable forces: mj_step, or its two halves (mj_step1:
  // kinematics and forces of the current state; mj_step2: integration; Euler and implicit only),
  // or mj_kinematics alone.
  void Step();
  void Step1();
  void Step2();
  void Kinematics();

  // True when MuJoCo warned since the last Reset() (or counted a warning in mjData); `message`
  // (may be null) gets the last warning's text.
  bool Warned(std::string* message) const;

  // Quantities of the state whose kinematics were computed last (after Step1/Kinematics: the
  // current state; after Step: the state before the step).
  // Node positions (site positions), 3 × #nodes, m.
  void NodePositions(Positions* positions) const;
  // The fastest node's speed, m/s.
  double MaxNodeSpeed() const;
  // Centre of mass of the whole model (point masses included), m.
  Eigen::Vector3d CenterOfMass() const;
  // Kinetic energy ½ q̇ᵀ M q̇, J (needs the mass matrix: after Step1 or Step).
  double KineticEnergy() const;
  // Step1(), then the state it computed: node positions (3 × #nodes, m), the fastest node's
  // speed (m/s) and the kinetic energy (J). Returns false, with `why` (not null) naming the
  // simulated time, when MuJoCo warned since the last Reset() or the state is not finite.
  bool Step1AndSample(Positions* positions, double* max_speed, double* kinetic_energy,
                      std::string* why);
  // Deepest penetration among the current rod–rod contacts, m (0: none).
  double MaxRodPenetration() const;
  // Body index of rod r.
  int RodBody(int r) const { return rod_body_[r]; }
  // Total mass of the model, kg.
  double total_mass() const;

 private:
  friend struct MujocoDispatch;
  void AddCableForces(mjData* d) const;

  const Structure& structure_;
  MujocoModelOptions options_;
  std::string xml_;
  std::unique_ptr<mjModel, void (*)(mjModel*)> model_;
  std::unique_ptr<mjData, void (*)(mjData*)> data_;
  double compile_time_s_ = std::numeric_limits<double>::quiet_NaN();
  std::vector<int> site_;      // per node: its site
  std::vector<int> body_;      // per node: the body (rod) it is on
  std::vector<int> rod_body_;  // per rod: its body
  std::vector<int> rod_geom_;  // per rod: its capsule
  std::vector<bool> is_rod_geom_;  // per geom: a rod capsule
  Eigen::VectorXd actuation_;
  mutable Eigen::Matrix<double, 6, Eigen::Dynamic> wrench_;  // scratch of AddCableForces
  mutable Eigen::VectorXd scratch_;                          // scratch of KineticEnergy
  Eigen::VectorXd cable_damping_;  // per cable: c, N·s/m
};

}  // namespace tensegrity
