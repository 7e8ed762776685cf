#include "formfind/closed_forms.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

namespace tensegrity {

double ExpandedOctahedronCableLength(double rod_length) { return std::sqrt(6.0) / 4.0 * rod_length; }

double RegularPrismTwistDegrees(int num_struts) { return 90.0 - 180.0 / num_struts; }

std::vector<double> PrismTwistAngles(const Positions& x, const std::vector<int>& bottom,
                                     const std::vector<int>& top) {
  if (bottom.empty() || bottom.size() != top.size()) {
    throw std::invalid_argument("PrismTwistAngles: " + std::to_string(bottom.size()) + " bottom and " +
                                std::to_string(top.size()) + " top nodes; must be the same number, >= 1");
  }
  const auto check = [&](int node) {
    if (node < 0 || node >= x.cols()) {
      throw std::invalid_argument("PrismTwistAngles: node " + std::to_string(node) + " out of range; " +
                                  "the configuration has " + std::to_string(x.cols()) + " nodes");
    }
  };
  const double n = static_cast<double>(bottom.size());
  Eigen::Vector3d bottom_centre = Eigen::Vector3d::Zero(), top_centre = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < bottom.size(); ++i) {
    check(bottom[i]);
    check(top[i]);
    bottom_centre += x.col(bottom[i]);
    top_centre += x.col(top[i]);
  }
  bottom_centre /= n;
  top_centre /= n;
  const Eigen::Vector3d axis = (top_centre - bottom_centre).normalized();
  std::vector<double> angles;
  angles.reserve(bottom.size());
  for (std::size_t i = 0; i < bottom.size(); ++i) {
    Eigen::Vector3d u = x.col(bottom[i]) - bottom_centre, w = x.col(top[i]) - top_centre;
    u -= axis.dot(u) * axis;
    w -= axis.dot(w) * axis;
    angles.push_back(std::atan2(axis.dot(u.cross(w)), u.dot(w)) * 180.0 / M_PI);
  }
  return angles;
}

std::vector<double> PrismTwistAngles(const Positions& x, int num_struts) {
  std::vector<int> bottom(num_struts > 0 ? num_struts : 0), top(bottom.size());
  for (int i = 0; i < num_struts; ++i) {
    bottom[i] = i;
    top[i] = num_struts + i;
  }
  return PrismTwistAngles(x, bottom, top);
}

}  // namespace tensegrity
