#include "simulate/mujoco_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include "formfind/internal/format.h"
#include "formfind/statics.h"

namespace tensegrity {
namespace {

using Clock = std::chrono::steady_clock;

// The model being stepped on this thread (its cables are the ones mjcb_passive applies), and the
// warnings MuJoCo raised on this thread since the last reset.
thread_local const MujocoCableModel* active_model = nullptr;
thread_local int thread_warnings = 0;
thread_local std::string thread_last_warning;

void OnMujocoWarning(const char* message) {
  ++thread_warnings;
  thread_last_warning = message;
}

// MuJoCo's error handler must not return into the engine, and no C++ exception may cross its C
// frames.
[[noreturn]] void OnMujocoError(const char* message) {
  std::fprintf(stderr, "tensegrity: MuJoCo error: %s\n", message);
  std::exit(1);
}

void ResetThreadWarnings() {
  thread_warnings = 0;
  thread_last_warning.clear();
}

// Makes `model` the one whose cables this thread's force evaluations apply, for one scope.
class ActiveScope {
 public:
  explicit ActiveScope(const MujocoCableModel* model) : previous_(active_model) {
    active_model = model;
  }
  ~ActiveScope() { active_model = previous_; }
  ActiveScope(const ActiveScope&) = delete;
  ActiveScope& operator=(const ActiveScope&) = delete;

 private:
  const MujocoCableModel* previous_;
};

const char* MjcfIntegratorName(MujocoIntegrator integrator) {
  switch (integrator) {
    case MujocoIntegrator::kEuler: return "Euler";
    case MujocoIntegrator::kImplicit: return "implicit";
    case MujocoIntegrator::kRk4: return "RK4";
  }
  return "?";
}

std::string Vector3Text(const Eigen::Vector3d& v) {
  return MjcfNumber(v.x()) + " " + MjcfNumber(v.y()) + " " + MjcfNumber(v.z());
}

// The cable damping is capped for stability at this time step or the model's, whichever is larger,
// so that every time step up to it simulates the same model.
constexpr double kDampingTimeStep = 0.002;

}  // namespace

double CapsuleRadius(const Rod& rod) { return rod.radius > 0 ? rod.radius : 1e-3 * rod.length; }

// The trampolines MuJoCo calls (a struct so that it may be MujocoCableModel's friend).
struct MujocoDispatch {
  static void Passive(const mjModel* m, mjData* d) {
    if (active_model != nullptr && active_model->model_.get() == m) active_model->AddCableForces(d);
  }
  static void Install() {
    static std::once_flag once;
    std::call_once(once, [] {
      mjcb_passive = &MujocoDispatch::Passive;
      mju_user_warning = &OnMujocoWarning;
      mju_user_error = &OnMujocoError;
    });
  }
};

const char* ToString(MujocoIntegrator integrator) {
  switch (integrator) {
    case MujocoIntegrator::kEuler: return "euler";
    case MujocoIntegrator::kImplicit: return "implicit";
    case MujocoIntegrator::kRk4: return "rk4";
  }
  return "?";
}

MujocoIntegrator MujocoIntegratorFromString(const std::string& name) {
  if (name == "euler") return MujocoIntegrator::kEuler;
  if (name == "implicit") return MujocoIntegrator::kImplicit;
  if (name == "rk4") return MujocoIntegrator::kRk4;
  throw std::invalid_argument("integrator '" + name + "': must be euler, implicit or rk4");
}

const char* ToString(RodJoint joint) {
  switch (joint) {
    case RodJoint::kFree: return "free";
    case RodJoint::kSlideBall: return "slide_ball";
  }
  return "?";
}

std::string MujocoVersion() { return mj_versionString(); }

std::string MjcfNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

bool MujocoModelOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& what) {
    if (why != nullptr) *why = what;
    return false;
  };
  auto finite_positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto finite_nonnegative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!finite_positive(time_step)) {
    return fail("time_step = " + MjcfNumber(time_step) + " s; must be finite and > 0");
  }
  if (!finite_nonnegative(translational_damping_rate)) {
    return fail("translational_damping_rate = " + MjcfNumber(translational_damping_rate) +
                " 1/s; must be finite and >= 0");
  }
  if (!finite_nonnegative(rotational_damping_rate)) {
    return fail("rotational_damping_rate = " + MjcfNumber(rotational_damping_rate) +
                " 1/s; must be finite and >= 0");
  }
  if (!finite_nonnegative(cable_damping_ratio)) {
    return fail("cable_damping_ratio = " + MjcfNumber(cable_damping_ratio) +
                "; must be finite and >= 0");
  }
  if (!gravity.allFinite()) return fail("gravity: must be finite");
  if (!finite_nonnegative(ground_friction)) {
    return fail("ground_friction = " + MjcfNumber(ground_friction) + "; must be finite and >= 0");
  }
  if (!finite_nonnegative(rod_friction)) {
    return fail("rod_friction = " + MjcfNumber(rod_friction) + "; must be finite and >= 0");
  }
  if (!finite_positive(contact_time_constant)) {
    return fail("contact_time_constant = " + MjcfNumber(contact_time_constant) +
                " s; must be finite and > 0");
  }
  if (!finite_positive(contact_damping_ratio)) {
    return fail("contact_damping_ratio = " + MjcfNumber(contact_damping_ratio) +
                "; must be finite and > 0");
  }
  for (size_t i = 0; i < node_masses.size(); ++i) {
    if (!finite_nonnegative(node_masses[i])) {
      return fail("node_masses[" + std::to_string(i) + "] = " + MjcfNumber(node_masses[i]) +
                  " kg; must be finite and >= 0");
    }
  }
  if (solver_iterations < 1) {
    return fail("solver_iterations = " + std::to_string(solver_iterations) + "; must be >= 1");
  }
  return true;
}

std::string MujocoModelXml(const Structure& structure, const Positions& pose,
                           const MujocoModelOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("MuJoCo model: " + why);
  if (pose.rows() != 3 || pose.cols() != structure.num_nodes() || !pose.allFinite()) {
    throw std::invalid_argument("MuJoCo model: pose must be 3 x " +
                                std::to_string(structure.num_nodes()) + " and finite");
  }
  if (!options.node_masses.empty() &&
      static_cast<int>(options.node_masses.size()) != structure.num_nodes()) {
    throw std::invalid_argument("MuJoCo model: node_masses has " +
                                std::to_string(options.node_masses.size()) +
                                " entries; must be empty or one per node (" +
                                std::to_string(structure.num_nodes()) + ")");
  }
  auto node_mass = [&](int i) { return options.node_masses.empty() ? 0.0 : options.node_masses[i]; };
  std::ostringstream xml;
  xml << "<mujoco model=\"tensegrity\">\n"
      << "  <option timestep=\"" << MjcfNumber(options.time_step) << "\" gravity=\""
      << Vector3Text(options.gravity) << "\" integrator=\""
      << MjcfIntegratorName(options.integrator) << "\" iterations=\""
      << options.solver_iterations << "\" jacobian=\"dense\">\n";
  if (!options.contacts) xml << "    <flag contact=\"disable\"/>\n";
  xml << "  </option>\n";
  xml << "  <default>\n"
      << "    <geom solref=\"" << MjcfNumber(options.contact_time_constant) << " "
      << MjcfNumber(options.contact_damping_ratio) << "\" friction=\""
      << MjcfNumber(options.rod_friction) << " 0.005 0.0001\"/>\n"
      << "  </default>\n"
      << "  <worldbody>\n";
  if (options.contacts && options.ground) {
    xml << "    <geom name=\"ground\" type=\"plane\" size=\"0 0 1\" priority=\"1\" friction=\""
        << MjcfNumber(options.ground_friction) << " 0.005 0.0001\"/>\n";
  }
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    const Eigen::Vector3d a = pose.col(rod.node_a), b = pose.col(rod.node_b);
    const Eigen::Vector3d half = 0.5 * (b - a);
    const double radius = CapsuleRadius(rod);
    // Mass and the largest principal moment about the body's centre of mass (the uniform rod as
    // a thin cylinder, the end masses as points): the scale of the damping coefficients.
    const double mass_a = node_mass(rod.node_a), mass_b = node_mass(rod.node_b);
    const double mass = rod.mass + mass_a + mass_b;
    const double length = 2 * half.norm();
    const double com_offset = mass > 0 ? (mass_b - mass_a) * 0.5 * length / mass : 0.0;
    const double moment = rod.mass * (length * length / 12 + radius * radius / 4) +
                          rod.mass * com_offset * com_offset +
                          mass_a * std::pow(0.5 * length + com_offset, 2) +
                          mass_b * std::pow(0.5 * length - com_offset, 2);
    const double translational = options.translational_damping_rate * mass;
    const double rotational = options.rotational_damping_rate * moment;
    xml << "    <body name=\"rod" << r << "\" pos=\"" << Vector3Text(0.5 * (a + b)) << "\">\n";
    if (options.joint == RodJoint::kFree) {
      xml << "      <joint name=\"rod" << r << "\" type=\"free\" damping=\""
          << MjcfNumber(translational) << "\"/>\n";
    } else {
      const char* axes[3] = {"1 0 0", "0 1 0", "0 0 1"};
      const char* names[3] = {"x", "y", "z"};
      for (int k = 0; k < 3; ++k) {
        xml << "      <joint name=\"rod" << r << "_" << names[k] << "\" type=\"slide\" axis=\""
            << axes[k] << "\" damping=\"" << MjcfNumber(translational) << "\"/>\n";
      }
      xml << "      <joint name=\"rod" << r << "_rotation\" type=\"ball\" damping=\""
          << MjcfNumber(rotational) << "\"/>\n";
    }
    xml << "      <geom name=\"rod" << r << "\" type=\"capsule\" size=\"" << MjcfNumber(radius)
        << "\" fromto=\"" << Vector3Text(-half) << " " << Vector3Text(half) << "\" mass=\""
        << MjcfNumber(rod.mass) << "\"/>\n";
    const int ends[2] = {rod.node_a, rod.node_b};
    const Eigen::Vector3d offsets[2] = {-half, half};
    for (int e = 0; e < 2; ++e) {
      if (node_mass(ends[e]) > 0) {
        xml << "      <geom name=\"mass" << ends[e] << "\" type=\"sphere\" size=\""
            << MjcfNumber(radius) << "\" pos=\"" << Vector3Text(offsets[e]) << "\" mass=\""
            << MjcfNumber(node_mass(ends[e])) << "\" contype=\"0\" conaffinity=\"0\" group=\"1\"/>\n";
      }
    }
    for (int e = 0; e < 2; ++e) {
      xml << "      <site name=\"node" << ends[e] << "\" pos=\"" << Vector3Text(offsets[e])
          << "\"/>\n";
    }
    xml << "    </body>\n";
  }
  xml << "  </worldbody>\n</mujoco>\n";
  return xml.str();
}

Eigen::VectorXd CableDampingCoefficients(const Structure& structure,
                                         const MujocoModelOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("MuJoCo model: " + why);
  std::vector<double> body_mass(structure.num_rods());
  for (int r = 0; r < structure.num_rods(); ++r) {
    const Rod& rod = structure.rod(r);
    body_mass[r] = rod.mass;
    if (!options.node_masses.empty()) {
      body_mass[r] += options.node_masses.at(rod.node_a) + options.node_masses.at(rod.node_b);
    }
  }
  Eigen::VectorXd damping = Eigen::VectorXd::Zero(structure.num_cables());
  for (int c = 0; c < structure.num_cables(); ++c) {
    const Cable& cable = structure.cable(c);
    const double ma = body_mass[structure.RodOfNode(cable.node_a)];
    const double mb = body_mass[structure.RodOfNode(cable.node_b)];
    const double reduced = ma + mb > 0 ? ma * mb / (ma + mb) : 0.0;
    damping[c] = std::min(options.cable_damping_ratio * 2 * std::sqrt(cable.stiffness * reduced),
                          reduced / (8 * std::max(options.time_step, kDampingTimeStep)));
  }
  return damping;
}

MujocoCableModel::MujocoCableModel(const Structure& structure, const Positions& pose,
                                   const MujocoModelOptions& options)
    : structure_(structure),
      options_(options),
      model_(nullptr, &mj_deleteModel),
      data_(nullptr, &mj_deleteData) {
  xml_ = MujocoModelXml(structure, pose, options);
  MujocoDispatch::Install();

  const auto t0 = Clock::now();
  ResetThreadWarnings();
  auto vfs = std::make_unique<mjVFS>();  // ~2 MB in 2.2: not on the stack
  mj_defaultVFS(vfs.get());
  const char* kFile = "tensegrity.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), kFile, static_cast<int>(xml_.size())) != 0) {
    throw std::runtime_error("MuJoCo: cannot make the in-memory model file");
  }
  const int index = mj_findFileVFS(vfs.get(), kFile);
  std::memcpy(vfs->filedata[index], xml_.data(), xml_.size());
  char error[1000] = "";
  model_.reset(mj_loadXML(kFile, vfs.get(), error, sizeof error));
  mj_deleteVFS(vfs.get());
  if (model_ == nullptr) throw std::runtime_error(std::string("MuJoCo: ") + error);
  if (thread_warnings > 0) {
    throw std::runtime_error("MuJoCo warned while compiling: " + thread_last_warning);
  }
  data_.reset(mj_makeData(model_.get()));
  compile_time_s_ = std::chrono::duration<double>(Clock::now() - t0).count();

  const int n = structure.num_nodes();
  site_.resize(n);
  body_.resize(n);
  for (int i = 0; i < n; ++i) {
    const std::string name = "node" + std::to_string(i);
    site_[i] = mj_name2id(model_.get(), mjOBJ_SITE, name.c_str());
    if (site_[i] < 0) throw std::logic_error("MuJoCo model lacks site " + name);
    body_[i] = model_->site_bodyid[site_[i]];
  }
  rod_body_.resize(structure.num_rods());
  rod_geom_.resize(structure.num_rods());
  is_rod_geom_.assign(model_->ngeom, false);
  for (int r = 0; r < structure.num_rods(); ++r) {
    const std::string name = "rod" + std::to_string(r);
    rod_body_[r] = mj_name2id(model_.get(), mjOBJ_BODY, name.c_str());
    rod_geom_[r] = mj_name2id(model_.get(), mjOBJ_GEOM, name.c_str());
    if (rod_body_[r] < 0 || rod_geom_[r] < 0) throw std::logic_error("MuJoCo model lacks " + name);
    is_rod_geom_[rod_geom_[r]] = true;
  }
  actuation_ = Eigen::VectorXd::Zero(structure.num_cables());
  wrench_.resize(6, structure.num_rods());
  scratch_.resize(model_->nv);
  cable_damping_ = CableDampingCoefficients(structure, options);
}

MujocoCableModel::~MujocoCableModel() {
  if (active_model == this) active_model = nullptr;
}

double MujocoCableModel::time() const { return data_->time; }

void MujocoCableModel::Reset() {
  mj_resetData(model_.get(), data_.get());
  ResetThreadWarnings();
}

void MujocoCableModel::SetActuation(const Eigen::VectorXd& actuation) {
  ValidateActuation(structure_, actuation);
  actuation_ = actuation;
}

void MujocoCableModel::Step() {
  ActiveScope scope(this);
  mj_step(model_.get(), data_.get());
}

void MujocoCableModel::Step1() {
  ActiveScope scope(this);
  mj_step1(model_.get(), data_.get());
}

void MujocoCableModel::Step2() {
  ActiveScope scope(this);
  mj_step2(model_.get(), data_.get());
}

void MujocoCableModel::Kinematics() { mj_kinematics(model_.get(), data_.get()); }

bool MujocoCableModel::Warned(std::string* message) const {
  int counted = 0;
  for (int w = 0; w < mjNWARNING; ++w) counted += data_->warning[w].number;
  if (thread_warnings == 0 && counted == 0) return false;
  if (message != nullptr) {
    *message = thread_last_warning.empty() ? std::string("(counted in mjData only)")
                                           : thread_last_warning;
  }
  return true;
}

// Adds every cable's tension, applied at its two end sites, to qfrc_passive (the site positions
// are those of the state being evaluated: mj_passive runs after the kinematics). The forces on
// each rod are summed into one wrench about its centre of mass first: one mj_applyFT (a dense
// Jacobian over every degree of freedom) per rod instead of per cable end.
void MujocoCableModel::AddCableForces(mjData* d) const {
  wrench_.setZero();  // per rod: force (rows 0-2) and torque about the centre of mass (3-5)
  auto add = [&](int node, const Eigen::Vector3d& point, const Eigen::Vector3d& force) {
    const int rod = structure_.RodOfNode(node);
    const Eigen::Map<const Eigen::Vector3d> com(d->xipos + 3 * body_[node]);
    wrench_.col(rod).head<3>() += force;
    wrench_.col(rod).tail<3>() += (point - com).cross(force);
  };
  for (int c = 0; c < structure_.num_cables(); ++c) {
    const Cable& cable = structure_.cable(c);
    const Eigen::Map<const Eigen::Vector3d> pa(d->site_xpos + 3 * site_[cable.node_a]);
    const Eigen::Map<const Eigen::Vector3d> pb(d->site_xpos + 3 * site_[cable.node_b]);
    const Eigen::Vector3d delta = pb - pa;
    const double length = delta.norm();
    if (!(length > 0)) continue;  // coincident ends: no direction
    double tension = CableTension(cable, length, actuation_[c]);
    if (cable_damping_[c] > 0 && length > cable.rest_length) {
      // l̇ = (v_b − v_a)·u; mj_objectVelocity gives [angular; linear] in the world frame.
      mjtNum va[6], vb[6];
      mj_objectVelocity(model_.get(), d, mjOBJ_SITE, site_[cable.node_a], va, 0);
      mj_objectVelocity(model_.get(), d, mjOBJ_SITE, site_[cable.node_b], vb, 0);
      const double rate = ((vb[3] - va[3]) * delta.x() + (vb[4] - va[4]) * delta.y() +
                           (vb[5] - va[5]) * delta.z()) / length;
      const double elastic = cable.stiffness * (length - cable.rest_length);
      tension += std::max(cable_damping_[c] * rate, -elastic);
    }
    const Eigen::Vector3d f = tension / length * delta;
    add(cable.node_a, pa, f);
    add(cable.node_b, pb, -f);
  }
  for (int r = 0; r < structure_.num_rods(); ++r) {
    const int body = rod_body_[r];
    const Eigen::Vector3d force = wrench_.col(r).head<3>(), torque = wrench_.col(r).tail<3>();
    mj_applyFT(model_.get(), d, force.data(), torque.data(), d->xipos + 3 * body, body,
               d->qfrc_passive);
  }
}

void MujocoCableModel::NodePositions(Positions* positions) const {
  positions->resize(3, structure_.num_nodes());
  for (int i = 0; i < structure_.num_nodes(); ++i) {
    const mjtNum* p = data_->site_xpos + 3 * site_[i];
    positions->col(i) = Eigen::Vector3d(p[0], p[1], p[2]);
  }
}

// Both joint layouts put the body origin's linear velocity in the world frame in the body's first
// three degrees of freedom and the angular velocity ω in the body frame in the next three, so a
// site at body-frame offset s moves at v + R (ω × s), R the body's orientation (xmat).
double MujocoCableModel::MaxNodeSpeed() const {
  double fastest = 0;
  for (int i = 0; i < structure_.num_nodes(); ++i) {
    const int body = body_[i];
    const int dof = model_->jnt_dofadr[model_->body_jntadr[body]];
    const mjtNum* qvel = data_->qvel + dof;
    const Eigen::Vector3d v(qvel[0], qvel[1], qvel[2]);
    const Eigen::Vector3d omega(qvel[3], qvel[4], qvel[5]);
    const mjtNum* s = model_->site_pos + 3 * site_[i];
    using RowMajor3d = Eigen::Matrix<mjtNum, 3, 3, Eigen::RowMajor>;  // MuJoCo's xmat layout
    const Eigen::Map<const RowMajor3d> rotation(data_->xmat + 9 * body);
    const Eigen::Vector3d node_velocity =
        v + rotation * omega.cross(Eigen::Vector3d(s[0], s[1], s[2]));
    fastest = std::max(fastest, node_velocity.norm());
  }
  return fastest;
}

Eigen::Vector3d MujocoCableModel::CenterOfMass() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double mass = 0;
  for (int b = 1; b < model_->nbody; ++b) {
    sum += model_->body_mass[b] * Eigen::Map<const Eigen::Vector3d>(data_->xipos + 3 * b);
    mass += model_->body_mass[b];
  }
  return sum / mass;
}

double MujocoCableModel::total_mass() const {
  double mass = 0;
  for (int b = 1; b < model_->nbody; ++b) mass += model_->body_mass[b];
  return mass;
}

double MujocoCableModel::KineticEnergy() const {
  mj_mulM(model_.get(), data_.get(), scratch_.data(), data_->qvel);
  return 0.5 * Eigen::Map<const Eigen::VectorXd>(data_->qvel, model_->nv).dot(scratch_);
}

bool MujocoCableModel::Step1AndSample(Positions* positions, double* max_speed,
                                      double* kinetic_energy, std::string* why) {
  Step1();
  std::string warning;
  if (Warned(&warning)) {
    *why = "MuJoCo warning at t = " + internal::FormatNumber(time(), 6) + " s: " + warning;
    return false;
  }
  NodePositions(positions);
  *max_speed = MaxNodeSpeed();
  *kinetic_energy = KineticEnergy();
  if (!positions->allFinite() || !std::isfinite(*max_speed) || !std::isfinite(*kinetic_energy)) {
    *why = "non-finite state at t = " + internal::FormatNumber(time(), 6) + " s";
    return false;
  }
  return true;
}

double MujocoCableModel::MaxRodPenetration() const {
  double deepest = 0;
  for (int k = 0; k < data_->ncon; ++k) {
    const mjContact& contact = data_->contact[k];
    if (is_rod_geom_[contact.geom1] && is_rod_geom_[contact.geom2]) {
      deepest = std::max(deepest, -contact.dist);
    }
  }
  return deepest;
}

}  // namespace tensegrity
