// Shared helpers of the loader fuzz targets: the contract check and bit-exact comparisons.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "formfind/structure.h"

namespace tensegrity::fuzz {

// Stops the fuzzer with a finding: libFuzzer reports the input that got here.
[[noreturn]] inline void Finding(const std::string& what) {
  std::fprintf(stderr, "FUZZ FINDING: %s\n", what.c_str());
  std::abort();
}

// Runs `load`, which may return normally or throw std::invalid_argument or std::runtime_error
// (the loaders' contract). Returns true when it returned. Any other exception escapes to
// libFuzzer, which reports it as a crash (deadly signal from std::terminate): a finding.
template <typename F>
bool LoadsOrRefuses(F&& load) {
  try {
    load();
    return true;
  } catch (const std::invalid_argument& e) {
    if (std::strlen(e.what()) == 0) Finding("std::invalid_argument with an empty message");
  } catch (const std::runtime_error& e) {
    if (std::strlen(e.what()) == 0) Finding("std::runtime_error with an empty message");
  }
  return false;
}

inline bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

template <typename A, typename B>
bool SameBits(const Eigen::DenseBase<A>& a, const Eigen::DenseBase<B>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    if (!SameBits(a.derived().data()[i], b.derived().data()[i])) return false;
  }
  return true;
}

// Aborts unless the two structures are equal bit for bit (names, positions, rods, cables).
inline void CheckSameStructure(const Structure& a, const Structure& b, const char* what) {
  auto fail = [&](const std::string& item) {
    Finding(std::string(what) + ": " + item + " differs");
  };
  if (a.node_names() != b.node_names()) fail("node_names");
  if (!SameBits(a.initial_positions(), b.initial_positions())) fail("initial_positions");
  if (a.num_rods() != b.num_rods()) fail("number of rods");
  for (int r = 0; r < a.num_rods(); ++r) {
    const Rod &p = a.rod(r), &q = b.rod(r);
    if (p.node_a != q.node_a || p.node_b != q.node_b || !SameBits(p.length, q.length) ||
        !SameBits(p.mass, q.mass) || !SameBits(p.radius, q.radius)) {
      fail("rod " + std::to_string(r));
    }
  }
  if (a.num_cables() != b.num_cables()) fail("number of cables");
  for (int c = 0; c < a.num_cables(); ++c) {
    const Cable &p = a.cable(c), &q = b.cable(c);
    if (p.node_a != q.node_a || p.node_b != q.node_b || !SameBits(p.rest_length, q.rest_length) ||
        !SameBits(p.stiffness, q.stiffness)) {
      fail("cable " + std::to_string(c));
    }
  }
  if (a.closed_faces().size() != b.closed_faces().size()) fail("number of closed faces");
}

// Checks what the Structure constructor promises, on a structure a loader returned.
inline void CheckValidStructure(const Structure& s, const char* what) {
  auto fail = [&](const std::string& rule) { Finding(std::string(what) + ": " + rule); };
  if (s.num_nodes() < 2 || s.num_rods() < 1) fail("a structure without a rod");
  if (static_cast<int>(s.node_names().size()) != s.num_nodes()) fail("one name per node");
  if (!s.initial_positions().allFinite()) fail("finite start positions");
  for (int i = 0; i < s.num_nodes(); ++i) {
    if (s.node_names()[i].empty()) fail("non-empty node names");
    const int r = s.RodOfNode(i);
    if (r < 0 || r >= s.num_rods()) fail("every node on a rod");
    if (s.OtherEnd(s.OtherEnd(i)) != i) fail("rod ends pair up");
  }
  for (const Rod& rod : s.rods()) {
    if (!(std::isfinite(rod.length) && rod.length > 0 && std::isfinite(rod.mass) && rod.mass > 0 &&
          std::isfinite(rod.radius) && rod.radius >= 0)) {
      fail("rod length, mass > 0 and radius >= 0, finite");
    }
  }
  for (const Cable& cable : s.cables()) {
    if (cable.node_a < 0 || cable.node_a >= s.num_nodes() || cable.node_b < 0 ||
        cable.node_b >= s.num_nodes() || cable.node_a == cable.node_b) {
      fail("cable ends in range and distinct");
    }
    if (!(std::isfinite(cable.rest_length) && cable.rest_length > 0 &&
          std::isfinite(cable.stiffness) && cable.stiffness >= 0)) {
      fail("cable rest length > 0 and stiffness >= 0, finite");
    }
  }
  for (const Face& face : s.closed_faces()) {
    for (int e = 0; e < 3; ++e) {
      const Cable& cable = s.cable(face.cables[e]);
      const int a = face.nodes[e], b = face.nodes[(e + 1) % 3];
      if (!((cable.node_a == a && cable.node_b == b) || (cable.node_a == b && cable.node_b == a))) {
        fail("closed face edges are its cables");
      }
    }
  }
}

}  // namespace tensegrity::fuzz
