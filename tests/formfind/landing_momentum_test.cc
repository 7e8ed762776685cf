// The momentum-aware roll (formfind/landing.h, PredictMomentumLanding): the rigid body's inertia
// against a discretised body, the impact against the rimless-wheel closed form, the energy of the
// fall against an integrated pendulum, and the impact of the full roll against the shared-node
// closed form.
#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "formfind/evaluation.h"
#include "formfind/landing.h"

namespace tensegrity {
namespace {

// An independent inertia: every rod cut into `pieces` point masses at the pieces' midpoints (the
// midpoint rule: relative error ~ 1/pieces²), plus the point masses of the mass model (end caps,
// half of each actuator at each end), summed as m (|r|² 1 − r rᵀ).
Eigen::Matrix3d DiscretisedInertia(const Structure& s, const Positions& x, const Eigen::Vector3d& p,
                                   int pieces = 4000) {
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  auto add = [&](double m, const Eigen::Vector3d& at) {
    const Eigen::Vector3d r = at - p;
    inertia += m * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
  };
  for (const Rod& rod : s.rods()) {
    for (int k = 0; k < pieces; ++k) {
      const double t = (k + 0.5) / pieces;
      add(rod.mass / pieces, (1 - t) * x.col(rod.node_a) + t * x.col(rod.node_b));
    }
  }
  const MassModel& mm = s.mass_model();
  for (int i = 0; i < static_cast<int>(mm.end_cap_masses.size()); ++i) add(mm.end_cap_masses[i], x.col(i));
  for (int c = 0; c < static_cast<int>(mm.actuator_masses.size()); ++c) {
    add(0.5 * mm.actuator_masses[c], x.col(s.cable(c).node_a));
    add(0.5 * mm.actuator_masses[c], x.col(s.cable(c).node_b));
  }
  return inertia;
}

// The regular octahedron (nodes 0 +x, 1 −x, 2 +y, 3 −y, 4 +z, 5 −z; rods the diagonals, cables
// the edges) with unequal rod masses, end caps and actuators so that nothing is symmetric.
Structure LopsidedOctahedron() {
  Positions x(3, 6);
  x << 1, -1, 0, 0, 0, 0,  //
      0, 0, 1, -1, 0, 0,   //
      0, 0, 0, 0, 1, -1;
  std::vector<Rod> rods = {{.node_a = 0, .node_b = 1, .length = 2, .mass = 1.0},
                           {.node_a = 2, .node_b = 3, .length = 2, .mass = 1.7},
                           {.node_a = 4, .node_b = 5, .length = 2, .mass = 0.6}};
  std::vector<Cable> cables;
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      if (a / 2 != b / 2) cables.push_back({.node_a = a, .node_b = b, .rest_length = 1, .stiffness = 1});
    }
  }
  MassModel masses;
  masses.end_cap_masses = {0.3, 0.05, 0.1, 0.0, 0.2, 0.4};
  masses.actuator_masses.assign(cables.size(), 0.0);
  masses.actuator_masses[0] = 0.25;
  masses.actuator_masses[5] = 0.15;
  return Structure({}, x, rods, cables, masses);
}

// A rimless wheel: n rods parallel to x at the vertices of a regular n-gon of circumradius r in
// the (y, z) plane, plus one rod on the axis (thin: it adds mass but no inertia about the axis).
Structure RimlessWheel(int n, double r, double rim_rod_mass, double axle_mass) {
  Positions x(3, 2 * n + 2);
  std::vector<Rod> rods;
  std::vector<Cable> cables;
  for (int k = 0; k < n; ++k) {
    const double angle = 2 * M_PI * k / n;
    x.col(2 * k) << 0, r * std::cos(angle), r * std::sin(angle);
    x.col(2 * k + 1) << 1, r * std::cos(angle), r * std::sin(angle);
    rods.push_back({.node_a = 2 * k, .node_b = 2 * k + 1, .length = 1, .mass = rim_rod_mass});
    cables.push_back({.node_a = 2 * k, .node_b = 2 * ((k + 1) % n), .rest_length = 1, .stiffness = 1});
  }
  x.col(2 * n) << 0, 0, 0;
  x.col(2 * n + 1) << 1, 0, 0;
  rods.push_back({.node_a = 2 * n, .node_b = 2 * n + 1, .length = 1, .mass = axle_mass});
  return Structure({}, x, rods, cables);
}

TEST(MomentumLanding, InertiaTensorMatchesADiscretisedBodyAndTheThinRodFormula) {
  const Structure s = LopsidedOctahedron();
  const Eigen::Vector3d p(0.3, -0.2, 0.7);
  const Eigen::Matrix3d exact = InertiaTensorAbout(s, s.initial_positions(), p);
  EXPECT_LT((exact - DiscretisedInertia(s, s.initial_positions(), p)).norm(), 1e-6 * exact.norm());
  // One rod of mass m and length L about its midpoint: m L² / 12 across, 0 along.
  const Structure wheel = RimlessWheel(5, 0.4, 0.7, 1.3);
  Eigen::Matrix3d axle = InertiaTensorAbout(wheel, wheel.initial_positions(), Eigen::Vector3d(0.5, 0, 0));
  const Eigen::Matrix3d rims = InertiaTensorAbout(RimlessWheel(5, 0.4, 0.7, 1e-300),
                                                  wheel.initial_positions(), Eigen::Vector3d(0.5, 0, 0));
  axle -= rims;
  EXPECT_NEAR(axle(0, 0), 0.0, 1e-12);
  EXPECT_NEAR(axle(1, 1), 1.3 / 12, 1e-12);
  EXPECT_NEAR(axle(2, 2), 1.3 / 12, 1e-12);
}

TEST(MomentumLanding, ImpactOnAParallelEdgeIsTheRimlessWheelRatio) {
  for (int n : {5, 8}) {
    const double r = 0.4, rim = 0.7, axle = 1.3;
    const Structure wheel = RimlessWheel(n, r, rim, axle);
    const double m = n * rim + axle, inertia_c = n * rim * r * r;  // about the axis through the CoM
    const double theta = 2 * M_PI / n;
    const Positions& x = wheel.initial_positions();
    // From pivoting about rim rod 0 onto rim rod 1 (both along +x; the ratio does not depend on
    // the sense).
    const double omega_before = 2.5;
    const double omega_after = RigidImpactAngularVelocity(wheel, x, x.col(0), Eigen::Vector3d::UnitX(),
                                                          omega_before, x.col(2), Eigen::Vector3d::UnitX());
    const double expected = (inertia_c + m * r * r * std::cos(theta)) / (inertia_c + m * r * r);
    EXPECT_NEAR(omega_after / omega_before, expected, 1e-12) << n << " spokes";
  }
}

// The pendulum about the tipping edge, integrated (RK4): from rest with the CoM a hair past the top
// to the angle `end` from the vertical; returns ω there. φ'' = (m g d / I) sin φ.
double IntegratedPendulumOmega(double m, double g, double d, double inertia, double end) {
  const double k = m * g * d / inertia, start = 1e-4;
  auto f = [&](const Eigen::Vector2d& y) { return Eigen::Vector2d(y[1], k * std::sin(y[0])); };
  auto rk4 = [&](const Eigen::Vector2d& y, double h) {
    const Eigen::Vector2d k1 = f(y), k2 = f(y + 0.5 * h * k1), k3 = f(y + 0.5 * h * k2), k4 = f(y + h * k3);
    return Eigen::Vector2d(y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4));
  };
  const double dt = 1e-3 / std::sqrt(k);
  Eigen::Vector2d y(start, 0.0);
  while (true) {
    const Eigen::Vector2d next = rk4(y, dt);
    if (next[0] >= end) break;
    y = next;
  }
  for (int i = 0; i < 3; ++i) y = rk4(y, (end - y[0]) / y[1]);  // land on the angle
  // The energy lost by not starting at φ = 0: ½Iω² += m g d (1 − cos start).
  return std::sqrt(y[1] * y[1] + 2 * k * (1 - std::cos(start)));
}

TEST(MomentumLanding, FallEnergyMatchesAnIntegratedPendulumAndImpactTheSharedNodeClosedForm) {
  const Structure s = LopsidedOctahedron();
  const Positions& x = s.initial_positions();
  const double g = 9.81, m = s.total_mass();
  const MomentumLandingPrediction p = PredictMomentumLanding(s, x, {0, 2, 4}, 0, {.gravity = g});
  ASSERT_FALSE(p.touchdowns.empty());
  const MomentumTouchdown& t = p.touchdowns.front();
  EXPECT_EQ(t.roll.landing_nodes, (std::array<int, 3>{0, 2, 5}));
  // The ground: the plane of (0, 2, 4), up toward the CoM; the edge 0 → 2.
  const Eigen::Vector3d a = x.col(0), com = CenterOfMass(s, x);
  Eigen::Vector3d up = (x.col(2) - a).cross(x.col(4) - a).normalized();
  if (up.dot(com - a) < 0) up = -up;
  const Eigen::Vector3d edge = (x.col(2) - a).normalized();
  const Eigen::Vector3d arm = (com - a) - (com - a).dot(edge) * edge;
  const double d = arm.norm();
  const Positions& landed = t.roll.landed_positions;
  const double h = (CenterOfMass(s, landed) - a).dot(up);
  const double inertia = edge.dot(DiscretisedInertia(s, x, a) * edge);
  EXPECT_NEAR(t.inertia_about_edge, inertia, 1e-6 * inertia);
  const double omega = IntegratedPendulumOmega(m, g, d, inertia, std::acos(h / d));
  EXPECT_NEAR(t.omega_before, omega, 1e-5 * omega);
  EXPECT_NEAR(t.kinetic_energy_before, m * g * (d - h), 1e-9);

  // The impact: e2 shares node x with e1, so H about x is I_x ω1 ê1 and
  // ω2 = ω1 ê2ᵀ I_x ê1 / ê2ᵀ I_x ê2 (I_x from the discretised body).
  const int shared = t.next_edge[0], touching = t.next_edge[1];
  ASSERT_EQ(touching, 5);
  ASSERT_TRUE(shared == 0 || shared == 2);
  const int opposite = shared == 0 ? 2 : 0;
  const Eigen::Vector3d px = landed.col(shared);
  const Eigen::Vector3d e1 = up.cross(t.roll.frame_y).normalized();  // the roll's sense
  EXPECT_GT((e1.cross(com - a)).dot(t.roll.frame_y), 0);  // carries the CoM outward
  Eigen::Vector3d e2 = (landed.col(touching) - px).normalized();
  if (e2.cross(landed.col(opposite) - px).dot(up) < 0) e2 = -e2;  // lifts the opposite node
  const Eigen::Matrix3d ix = DiscretisedInertia(s, landed, px);
  const double omega2 = t.omega_before * e2.dot(ix * e1) / e2.dot(ix * e2);
  EXPECT_NEAR(t.omega_after, omega2, 1e-5 * std::abs(omega2));
  EXPECT_NEAR(t.inertia_about_next_edge, e2.dot(ix * e2), 1e-6 * e2.dot(ix * e2));
  EXPECT_LT(t.omega_after, t.omega_before);  // an inelastic impact
  // The barrier: the CoM's rise until it is above e2.
  const Eigen::Vector3d landed_com = CenterOfMass(s, landed);
  const Eigen::Vector3d r2 = landed_com - px;
  const double rise = (r2 - r2.dot(e2) * e2).norm() - (landed_com - a).dot(up);
  EXPECT_NEAR(t.barrier, m * g * rise, 1e-9);
  const double kinetic = t.omega_after > 0 ? 0.5 * e2.dot(ix * e2) * omega2 * omega2 : 0.0;
  EXPECT_NEAR(t.energy_margin, kinetic - m * g * rise, 1e-5 * (kinetic + m * g * rise));
  // The regular octahedron's faces are a barrier as high as the fall: it rests where it landed.
  EXPECT_FALSE(t.rolls_on);
  EXPECT_EQ(p.touchdowns.size(), 1u);
  EXPECT_EQ(p.faces_passed, 0);
  EXPECT_EQ(p.rest_nodes, (std::array<int, 3>{0, 2, 5}));

  // Retention scales the kinetic energy after the impact, nothing before it.
  const MomentumLandingPrediction half =
      PredictMomentumLanding(s, x, {0, 2, 4}, 0, {.gravity = g, .impact_energy_retention = 0.5});
  EXPECT_DOUBLE_EQ(half.touchdowns.front().omega_before, t.omega_before);
  EXPECT_NEAR(half.touchdowns.front().kinetic_energy_after, 0.5 * t.kinetic_energy_after, 1e-12);
}

// A cone rolling about its apex: a convex base polygon whose node 0 sticks far out (radius 0.8
// against about 0.45), then nodes 20 degrees apart (rods join nodes k and k + 6; an axle from the
// polygon's centre to the apex). Every pivot passes through the apex. Falling from over node 0
// gives enough energy to pass faces; each roll's energy is the last impact's plus the fall of the
// CoM in between.
TEST(MomentumLanding, AConeFallingOverAWideGapRollsOnOverNarrowOnesWithEnergyCarried) {
  const std::vector<double> angles = {0, 40, 60, 80, 100, 120, 140, 180, 230, 280, 310, 335};  // degrees
  const std::vector<double> radii = {0.8, 0.52, 0.49, 0.47, 0.455, 0.445, 0.44, 0.44, 0.45, 0.5, 0.58, 0.68};
  const double length = 0.6;
  Positions x(3, 14);
  std::vector<Rod> rods;
  std::vector<Cable> cables;
  for (int k = 0; k < 12; ++k) {
    const double t = angles[k] * M_PI / 180;
    x.col(k) << 0, radii[k] * std::cos(t), radii[k] * std::sin(t);
  }
  x.col(12) << 0, 0, 0;       // the polygon's centre
  x.col(13) << length, 0, 0;  // the apex
  for (int k = 0; k < 6; ++k) {
    rods.push_back({.node_a = k, .node_b = k + 6, .length = (x.col(k) - x.col(k + 6)).norm(), .mass = 0.5});
  }
  rods.push_back({.node_a = 12, .node_b = 13, .length = length, .mass = 0.2});
  // Polygon order: 0..5 then 6..11 (angles increase).
  for (int k = 0; k < 12; ++k) {
    cables.push_back({.node_a = k, .node_b = (k + 1) % 12, .rest_length = 0.1, .stiffness = 1});
    cables.push_back({.node_a = k, .node_b = 13, .rest_length = 0.1, .stiffness = 1});
  }
  const Structure cone({}, x, rods, cables);
  const double g = 9.81, m = cone.total_mass();
  // On (apex, node 11 at 340°, node 0 at 0°), tipping over (apex, 0) away from node 11: toward
  // node 1 at 80°.
  const MomentumLandingPrediction p =
      PredictMomentumLanding(cone, x, {13, 0, 11}, 0, {.gravity = g, .max_faces = 4});
  ASSERT_GE(p.touchdowns.size(), 2u);
  EXPECT_EQ(p.touchdowns.front().roll.touching_node, 1);
  EXPECT_EQ(p.faces_passed, static_cast<int>(p.touchdowns.size()) - 1);
  const Eigen::Vector3d origin = p.touchdowns.front().roll.frame_origin;
  const Eigen::Vector3d up = p.touchdowns.front().roll.frame_z;
  for (std::size_t i = 0; i < p.touchdowns.size(); ++i) {
    const MomentumTouchdown& t = p.touchdowns[i];
    // Every pivot through the apex; the rolls go round the polygon: 1, 2, 3, ...
    EXPECT_TRUE(t.pivot_edge[0] == 13 || t.pivot_edge[1] == 13) << i;
    EXPECT_EQ(t.roll.touching_node, static_cast<int>(i) + 1) << i;
    EXPECT_EQ(t.next_edge, (std::array<int, 2>{13, static_cast<int>(i) + 1})) << i;
    for (int node : t.roll.landing_nodes) {
      EXPECT_NEAR((t.roll.landed_positions.col(node) - origin).dot(up), 0.0, 1e-9) << i;
    }
    if (i + 1 == p.touchdowns.size()) break;
    const MomentumTouchdown& next = p.touchdowns[i + 1];
    EXPECT_TRUE(t.rolls_on) << i;
    EXPECT_GT(t.energy_margin, 0) << i;
    EXPECT_EQ(next.pivot_edge, t.next_edge) << i;
    const double fall = (CenterOfMass(cone, t.roll.landed_positions) - origin).dot(up) -
                        (CenterOfMass(cone, next.roll.landed_positions) - origin).dot(up);
    EXPECT_NEAR(next.kinetic_energy_before, t.kinetic_energy_after + m * g * fall, 1e-9) << i;
    EXPECT_NEAR(0.5 * next.inertia_about_edge * next.omega_before * next.omega_before,
                next.kinetic_energy_before, 1e-9) << i;
  }
  // The quasi-static prediction stops at the first touchdown; this one goes further.
  EXPECT_NE(p.rest_nodes, (std::array<int, 3>{0, 1, 13}));
  // The first landing triangle cannot hold it (the CoM's ground projection is already beyond the
  // next pivot: no barrier); the rigid impact carries it three faces further, to the cap.
  EXPECT_EQ(p.touchdowns.front().barrier, 0.0);
  EXPECT_TRUE(p.capped);
  EXPECT_EQ(p.faces_passed, 3);
  // Keeping 1% of the energy at each impact: it tips off the first triangle (statically) and stops
  // on the second.
  const MomentumLandingPrediction damped =
      PredictMomentumLanding(cone, x, {13, 0, 11}, 0, {.gravity = g, .impact_energy_retention = 0.01});
  EXPECT_EQ(damped.faces_passed, 1);
  EXPECT_FALSE(damped.capped);
  EXPECT_EQ(damped.rest_nodes, (std::array<int, 3>{1, 2, 13}));
  EXPECT_LT(damped.touchdowns.back().energy_margin, 0);
}

TEST(MomentumLanding, BadInputIsRefusedWithTheRule) {
  const Structure s = LopsidedOctahedron();
  const Positions& x = s.initial_positions();
  auto message = [&](const MomentumLandingOptions& o) {
    try {
      PredictMomentumLanding(s, x, {0, 2, 4}, 0, o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({.gravity = 0}).find("gravity"), std::string::npos);
  EXPECT_NE(message({.gravity = std::nan("")}).find("must be finite and > 0"), std::string::npos);
  EXPECT_NE(message({.impact_energy_retention = 0}).find("impact_energy_retention"), std::string::npos);
  EXPECT_NE(message({.impact_energy_retention = 1.5}).find("(0, 1]"), std::string::npos);
  EXPECT_NE(message({.max_faces = 0}).find("max_faces"), std::string::npos);
  EXPECT_THROW(PredictMomentumLanding(s, x, {0, 2, 2}, 0), std::invalid_argument);
  EXPECT_THROW(PredictMomentumLanding(s, Positions(3, 5), {0, 2, 4}, 0), std::invalid_argument);
  EXPECT_THROW(RigidImpactAngularVelocity(s, x, x.col(0), Eigen::Vector3d::Zero(), 1.0, x.col(2),
                                          Eigen::Vector3d::UnitX()),
               std::invalid_argument);
  EXPECT_THROW(InertiaTensorAbout(s, x, Eigen::Vector3d::Constant(std::nan(""))), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
