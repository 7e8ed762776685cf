// Answers of `tensegrity search --strategy nlopt:LD_SLSQP --solver newton --objective robust
// --max-evaluations 2000 --seed N` on main before the landing check (issue 10), weightless
// six-strut ball: their forces (N, one per cable) and equilibria (3 x 12, m), as written in the
// result's "best". Seed 1's lands and stands under six-strut-berkeley's masses (MuJoCo agrees);
// seed 3's folds after landing (MuJoCo: it rests low on no single face). The landing tests
// (step_check_test.cc, simulate/step_verification_test.cc) share them.
#pragma once

#include <Eigen/Core>

#include "formfind/structure.h"

namespace tensegrity::step_test {

// Seed 1: score -0.079158232805745299 m on face 6, edge 1.
inline Eigen::VectorXd StandsOnLandingForces() {
  Eigen::VectorXd f(24);
  f << 0.0, 0.7325755901915376, 0.0, 0.0,
      0.0, 44.53046491609, 45.0, 0.0,
      6.245004513516506e-16, 45.0, 43.964278650500404, 45.0,
      45.0, 0.0, 3.903127820947816e-16, 0.0,
      45.0, 0.0, 0.0, 0.0,
      44.67631739114423, 3.122502256758253e-16, 8.586881206085195e-16, 45.0;
  return f;
}
inline Positions StandsOnLandingPositions() {
  Positions p(3, 12);
  const double xyz[12][3] = {{0.0, 0.2132217261187137, 0.345},
      {0.0, 0.2132217261187137, -0.345},
      {-0.023128656631754, -0.06547901061214127, 0.22305586961402374},
      {0.023118843104982197, -0.19756408064807535, -0.45260284826187475},
      {0.21985694165001876, 0.393945056543878, 0.01694838940144719},
      {0.10976552438646195, -0.2497107470556901, -0.20595761396655493},
      {-0.18733848604689252, 0.35935646413488986, -0.029937027425238936},
      {-0.14218026904157777, -0.3291014189006932, -0.03923642111860269},
      {0.33062149266606733, 0.06728342809158105, 0.07520933538111715},
      {-0.3568991829812629, 0.05285131804833515, 0.13184002279649382},
      {0.3294050906485494, 0.12146339590606506, -0.32373443454039286},
      {-0.30888943233783295, -0.07266930461686191, -0.14768729166876832}};
  for (int i = 0; i < 12; ++i) p.col(i) << xyz[i][0], xyz[i][1], xyz[i][2];
  return p;
}
inline constexpr double kStandsOnLandingScore = -0.0791582328057453;
inline constexpr int kStandsOnLandingFace = 6;

// Seed 3: score -0.083269301539054763 m on face 6, edge 0.
inline Eigen::VectorXd FoldsOnLandingForces() {
  Eigen::VectorXd f(24);
  f << 8.395381643591921e-15, 43.1850092456198, 42.766572641109796, 1.8178302674132338,
      45.0, 1.815563087042589e-15, 0.0, 45.0,
      0.0, 45.0, 1.789950031091059e-16, 1.1952647548150653e-15,
      6.294398927224287e-15, 3.415200178919115e-16, 44.99999999999999, 3.307438957266293e-14,
      0.0, 0.0, 45.0, 1.716148454751901e-15,
      9.574873217954874e-16, 45.0, 0.0, 39.56845051834625;
  return f;
}
inline Positions FoldsOnLandingPositions() {
  Positions p(3, 12);
  const double xyz[12][3] = {{0.0, 0.2132217261187137, 0.345},
      {0.0, 0.2132217261187137, -0.345},
      {-0.11357412411396439, -0.17975948292141541, 0.3586520467702287},
      {0.11999751235590805, -0.06982673035793532, -0.281237850439129},
      {0.1345989503415183, 0.3374255417054821, -0.08237035799673707},
      {0.19947392924508583, -0.3315795690775375, 0.0735892484995005},
      {-0.13172547190125178, 0.4299090916792748, 0.05028619578386256},
      {-0.1906500323042543, -0.2572261511101305, 0.028536384335073835},
      {0.2788252427224422, -0.0178266974143493, 0.18121635277677794},
      {-0.3998801627659138, 0.10546984917418814, 0.19724551870102003},
      {0.3758994493352148, -0.035104088128503866, -0.22972972402296318},
      {-0.2785399042143053, 0.12953982327517105, -0.08584951355819878}};
  for (int i = 0; i < 12; ++i) p.col(i) << xyz[i][0], xyz[i][1], xyz[i][2];
  return p;
}
inline constexpr double kFoldsOnLandingScore = -0.08326930153905476;
inline constexpr int kFoldsOnLandingFace = 6;

}  // namespace tensegrity::step_test
