// The tensegrity structure model: nodes, isolated rigid rods and elastic cables.
//
// Units throughout the toolkit: metres, newtons, kilograms, seconds.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace tensegrity {

// Node positions, one column per node: 3 × #nodes, metres.
using Positions = Eigen::Matrix3Xd;

// A rigid rod (strut) between two nodes. Every node lies on exactly one rod (isolated rods).
struct Rod {
  int node_a = -1;        // index of the first end node
  int node_b = -1;        // index of the second end node
  double length = 0.0;    // rod length R0, m, > 0 (Table 1: 0.69 m)
  double mass = 1.0;      // rod mass, kg, > 0; uniform along the rod (for the centre of mass)
  double radius = 0.00635;  // rod radius, m, >= 0 (robots of this family: 12.7 mm diameter)
};

// A linearly elastic, tension-only cable between two nodes (paper eq. (9)).
// Its tension is F^a + stiffness * max(length - rest_length, 0), where F^a is the actuation force.
struct Cable {
  int node_a = -1;           // index of the first end node
  int node_b = -1;           // index of the second end node
  double rest_length = 0.0;  // l0, m, > 0 (Table 1: 0.341 m)
  double stiffness = 0.0;    // k, N/m, >= 0 (Table 1: 450 N/m)
};

// A closed face: a triangle whose three edges are all cables (a 3-cycle of the cable graph).
// Edge e joins nodes[e] and nodes[(e + 1) % 3] and is cable cables[e].
struct Face {
  std::array<int, 3> nodes{};
  std::array<int, 3> cables{};
};

// Point masses, gravity and ground of the physical robot (docs/masses-and-gravity.md). All off by
// default (the paper's weightless model, whose CoM is the rods' mass-weighted midpoint mean).
// Rod masses live in Rod::mass; a rod's mass is uniform, which for the CoM and for gravity's work
// is the same as half of it at each end node.
struct MassModel {
  // Point mass at each node (an end cap with its fittings), kg, finite and >= 0; one per node, or
  // empty for none.
  std::vector<double> end_cap_masses;
  // Mass of each cable's actuator (the paper's robot carries one linear actuator at the middle of
  // every cable), kg, finite and >= 0, lumped half onto each end node; one per cable, or empty.
  std::vector<double> actuator_masses;
  // Gravitational acceleration, m/s², finite; zero: weightless (the paper). Earth: (0, 0, −9.81).
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();
  // Coulomb friction coefficient between the nodes and the ground, finite and >= 0 (1: MuJoCo's
  // default sliding friction; not measured on any robot).
  double ground_friction = 1.0;

  // True when any point mass is non-zero.
  bool has_point_masses() const;
  // True when gravity is not the zero vector.
  bool has_gravity() const { return gravity.squaredNorm() > 0; }
  // Checks sizes (#nodes, #cables) and values; false with a message naming the item, value and rule.
  bool IsValid(int num_nodes, int num_cables, std::string* why) const;
};

// An immutable, validated tensegrity of isolated rods.
class Structure {
 public:
  // Builds and validates a structure. `names` may be empty (nodes are then named n0, n1, ...).
  // Throws std::invalid_argument naming the item, value and rule when: a coordinate is not finite;
  // a node index is out of range; a rod or cable joins a node to itself; a node lies on no rod or
  // on more than one rod (rods must be isolated); a rod length or mass is not finite and > 0; a
  // rod radius is negative; a cable rest length is not finite and > 0; a stiffness is not finite
  // and >= 0; two cables join the same pair of nodes; names are duplicated or of the wrong count;
  // the mass model is invalid (MassModel::IsValid: a negative or non-finite mass, a list of the
  // wrong length, a non-finite gravity component, a negative friction).
  Structure(std::vector<std::string> names, Positions initial_positions, std::vector<Rod> rods,
            std::vector<Cable> cables, MassModel mass_model = {});

  int num_nodes() const { return static_cast<int>(initial_positions_.cols()); }
  int num_rods() const { return static_cast<int>(rods_.size()); }
  int num_cables() const { return static_cast<int>(cables_.size()); }

  const std::vector<std::string>& node_names() const { return names_; }
  // Start configuration for form-finding, 3 × #nodes.
  const Positions& initial_positions() const { return initial_positions_; }
  const std::vector<Rod>& rods() const { return rods_; }
  const std::vector<Cable>& cables() const { return cables_; }
  const Rod& rod(int r) const { return rods_[r]; }
  const Cable& cable(int c) const { return cables_[c]; }

  // The closed faces (3-cycles of the cable graph), in a deterministic order: sorted by their
  // node triples. The six-strut ball has 8.
  const std::vector<Face>& closed_faces() const { return closed_faces_; }

  // The rod a node lies on, and the node at the rod's other end.
  int RodOfNode(int node) const { return rod_of_node_[node]; }
  int OtherEnd(int node) const;

  // Index of the node with this name, or throws std::invalid_argument ("unknown node 'x'").
  int NodeIndex(const std::string& name) const;

  // Index of the cable joining nodes a and b (either order), or -1.
  int FindCable(int a, int b) const;

  // Human-readable labels for messages: "cable 12 (n3-n7)", "rod 2 (n4-n5)".
  std::string CableLabel(int c) const;
  std::string RodLabel(int r) const;

  // Total mass, kg: the rods' masses plus every point mass (end caps, actuators).
  double total_mass() const;

  // Point masses, gravity and ground friction (off by default).
  const MassModel& mass_model() const { return mass_model_; }
  // The same structure with another mass model (validated as by the constructor).
  Structure WithMassModel(MassModel mass_model) const;
  // The same structure with these rod masses (kg, one per rod) and mass model (validated as by
  // the constructor). Throws std::invalid_argument when rod_masses has not one entry per rod.
  Structure WithMasses(const std::vector<double>& rod_masses, MassModel mass_model) const;

 private:
  void Validate() const;
  void DeriveClosedFaces();

  std::vector<std::string> names_;
  Positions initial_positions_;
  std::vector<Rod> rods_;
  std::vector<Cable> cables_;
  std::vector<int> rod_of_node_;
  std::vector<Face> closed_faces_;
  MassModel mass_model_;
};

// Per-node lumped masses, kg (#nodes): half of each rod's mass at each of its ends, plus the
// node's end cap, plus half of the actuator mass of every cable ending there. Their sum is
// total_mass(); Σ m_i x_i / Σ m_i is the centre of mass (formfind/evaluation.h); Σ m_i g·x_i is
// the work of gravity (exact for uniform rods).
Eigen::VectorXd NodeMasses(const Structure& structure);

// Parameters of the built-in six-strut ball; defaults are Table 1 of the paper.
struct SixStrutOptions {
  double rod_length = 0.69;       // R0, m (Table 1)
  double rest_length = 0.341;     // l0 of every cable, m (Table 1)
  double stiffness = 450.0;       // k of every cable, N/m (Table 1)
  double rod_mass = 1.0;          // kg per rod; equal masses make the CoM the mean of the nodes
  double rod_radius = 0.00635;    // m (12.7 mm diameter rods)
  bool IsValid(std::string* why) const;
  bool operator==(const SixStrutOptions&) const = default;
};

// The six-strut ball robot (6 rods, 24 cables, 12 nodes) starting from the regular icosahedron
// scaled so that each rod is R0 long (docs/architecture.md): nodes (0, ±1, ±φ), (±1, ±φ, 0), (±φ, 0, ±1);
// rods join the points that differ only in the sign of the φ coordinate; cables are the
// icosahedron's edges less the 6 short edges between parallel rods.
// Throws std::invalid_argument if the options are invalid.
Structure SixStrutBall(const SixStrutOptions& options = {});

// Parameters of a regular n-strut prism (a twisted n-gonal prism).
struct PrismOptions {
  int num_struts = 3;              // n >= 3
  double radius = 0.5;             // circumradius of the two end polygons at the start, m
  double height = 1.0;             // distance between the end polygons at the start, m
  double rest_length_ratio = 0.8;  // cable rest length / its start length, in (0, 1]
  double stiffness = 1000.0;       // k of every cable, N/m
  double rod_mass = 1.0;           // kg per rod
  double rod_radius = 0.00635;     // m
  bool IsValid(std::string* why) const;
  bool operator==(const PrismOptions&) const = default;
};

// A regular n-strut prism: bottom nodes b0..b(n-1) and top nodes t0..t(n-1) on two parallel
// n-gons (z = 0 and z = height), initially untwisted. Rod i joins b_i to t_{i+1}; cables are the
// bottom and top polygon edges and the verticals b_i–t_i. Rod lengths are the start lengths; cable
// rest lengths are rest_length_ratio × their start lengths. At the symmetric equilibrium every
// vertical cable spans 90° − 180°/n about the prism's axis and every rod 90° + 180°/n: with this
// pairing t_i is turned from b_i by 90° − 180°/n, counterclockwise seen from the top (vertices are
// numbered counterclockwise), whatever the radius, height and stiffness; with rods b_i–t_i it
// would be the rod's 90° + 180°/n. tests/formfind/dynamic_relaxation_test.cc derives and checks it.
Structure RegularPrism(const PrismOptions& options = {});

}  // namespace tensegrity
