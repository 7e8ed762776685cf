// Stacked prism towers: a size-scalable tensegrity family for growth studies (bench/
// growth_benchmark.cc). Every stage is a regular n-strut prism (structure.h, RegularPrism);
// consecutive stages overlap in height and are joined only by cables, so every node stays on
// exactly one rod (isolated rods), as Structure requires.
#pragma once

#include <string>

#include "formfind/structure.h"

namespace tensegrity {

// Parameters of a stacked prism tower.
struct TowerOptions {
  int num_stages = 2;              // k, number of prism stages, >= 1
  int num_struts = 3;              // n, rods per stage, >= 3
  double radius = 0.5;             // circumradius of every stage's end polygons at the start, m, > 0
  double height = 1.0;             // height of one stage at the start, m, > 0
  double overlap = 0.2;            // stage s's bottom lies this far below stage s-1's top, m, in [0, height)
  double rest_length_ratio = 0.8;  // cable rest length / its start length, in (0, 1]
  double stiffness = 1000.0;       // k of every cable, N/m, >= 0
  double rod_mass = 1.0;           // kg per rod, > 0
  double rod_radius = 0.00635;     // m, >= 0

  // True when every field is in range; otherwise false and, if `why` is not null, a message
  // naming the field, its value and the rule.
  bool IsValid(std::string* why) const;
  bool operator==(const TowerOptions&) const = default;
};

// A tower of k stages. Stage s (0-based) has bottom nodes s.b0..s.b(n-1) at z = s·(height −
// overlap) and top nodes s.t0..s.t(n-1) one height above, on n-gons of the given radius turned
// by s·π/n about the z axis, so that stage s's bottom nodes sit angularly midway between stage
// s−1's top nodes. Within a stage: rod b_i–t_{i+1}, cables along the bottom and top polygons and
// the verticals b_i–t_i (as RegularPrism). Between stages s−1 and s: cables from s.b_i to
// (s−1).t_i and (s−1).t_{i+1}, its two angular neighbours. Counts: 2nk nodes, nk rods,
// 3nk + 2n(k−1) cables. Node numbering: stage s occupies nodes 2ns .. 2n(s+1)−1, bottom first.
// Rod lengths are the start lengths; cable rest lengths are rest_length_ratio × start lengths.
// Throws std::invalid_argument with IsValid's message when the options are invalid.
Structure PrismTower(const TowerOptions& options = {});

}  // namespace tensegrity
