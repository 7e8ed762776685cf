// Forces of the six-strut ball's steps that the step-check tests share (step_check_test.cc,
// grounded_step_check_test.cc); bench/step_benchmark.cc has the same steps among its own.
#pragma once

#include <Eigen/Core>

namespace tensegrity::step_test {

// A paper-style step (`search --strategy evolution --generations 20 --samples 100 --seed 1` on
// main: score −0.0348 m): its score crosses zero smoothly along the ramp.
inline Eigen::VectorXd PaperStyleForces() {
  Eigen::VectorXd f(24);
  f << 0.0, 41.97027014509158, 44.47968212636539, 0.5856644854399828, 33.81130854554618, 0.0,
      42.97039073163127, 37.63929349139637, 0.0, 0.0, 45.0, 45.0, 45.0, 0.0, 0.0, 1.425169156876911,
      45.0, 0.9177707617832898, 32.879473511950394, 21.82292131535924, 0.0, 19.421653990219873,
      8.688977898348051, 45.0;
  return f;
}

// A deep answer of the issue (nlopt:LN_COBYLA, 2000 solves, --rod-radius 0.00635, seed 9 on main:
// score −0.165 m) that sits just past a snap-through of the ramp.
inline Eigen::VectorXd FoldForces() {
  Eigen::VectorXd f(24);
  f << 14.187018998507956, 43.3273090041974, 21.78295622452223, 0.13126756621748012,
      0.31016238077822966, 22.64864391487792, 43.84132301884233, 1.1200834534601274,
      0.04999484332263627, 43.624738342920026, 44.98662913042278, 44.50714647676789,
      44.72372461609002, 0.2891845516159571, 3.473710006385125, 0.26243633835432095,
      44.5015373510798, 0.5369876999777351, 0.4531942811141337, 0.4266494689681477,
      44.48098405194136, 2.623910152837066, 0.9114584344136035, 42.96606339894648;
  return f;
}

}  // namespace tensegrity::step_test
