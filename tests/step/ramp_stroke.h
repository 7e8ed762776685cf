// The check of a ramp's recorded cable stroke that the step-check tests share (step_check_test.cc,
// grounded_step_check_test.cc): the stroke by brute force at the recorded points.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "formfind/structure.h"
#include "step/step_check.h"

namespace tensegrity::step_test {

// The ramp's stroke by brute force at its recorded points: each cable's length |x_b − x_a| at
// every point, its shortest and longest (the first point attaining each) against RampResult's and
// each point's own extremes.
inline void ExpectStrokeIsTheLengthsAtTheRecordedPoints(const Structure& structure, const RampResult& path) {
  const int cables = structure.num_cables();
  ASSERT_FALSE(path.points.empty());
  ASSERT_EQ(path.cable_min_length.size(), cables);
  for (int c = 0; c < cables; ++c) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    double lo_at = std::nan(""), hi_at = std::nan("");
    for (const RampPoint& p : path.points) {
      ASSERT_EQ(p.positions.cols(), structure.num_nodes());
      const Cable& cable = structure.cable(c);
      const double length = (p.positions.col(cable.node_a) - p.positions.col(cable.node_b)).norm();
      if (length < lo) lo = length, lo_at = p.fraction;
      if (length > hi) hi = length, hi_at = p.fraction;
    }
    EXPECT_NEAR(path.cable_min_length[c], lo, 1e-15) << "cable " << c;
    EXPECT_NEAR(path.cable_max_length[c], hi, 1e-15) << "cable " << c;
    EXPECT_EQ(path.cable_min_length_fraction[c], lo_at) << "cable " << c;
    EXPECT_EQ(path.cable_max_length_fraction[c], hi_at) << "cable " << c;
  }
  for (const RampPoint& p : path.points) {
    Eigen::VectorXd lengths(cables);
    for (int c = 0; c < cables; ++c) {
      const Cable& cable = structure.cable(c);
      lengths[c] = (p.positions.col(cable.node_a) - p.positions.col(cable.node_b)).norm();
    }
    EXPECT_NEAR(p.min_cable_length, lengths.minCoeff(), 1e-15) << "at " << p.fraction;
    EXPECT_NEAR(p.max_cable_length, lengths.maxCoeff(), 1e-15) << "at " << p.fraction;
    EXPECT_NEAR(lengths[p.min_cable], lengths.minCoeff(), 1e-15) << "at " << p.fraction;
    EXPECT_NEAR(lengths[p.max_cable], lengths.maxCoeff(), 1e-15) << "at " << p.fraction;
  }
}

}  // namespace tensegrity::step_test
