// The MJCF export (simulate/mjcf_export.h) loads in plain MuJoCo (no callbacks of this toolkit)
// and settles where the toolkit's own simulation settles.
#include "simulate/mjcf_export.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>
#include <mujoco/mujoco.h>

#include "formfind/evaluation.h"
#include "formfind/model_json.h"
#include "formfind/structure.h"

namespace tensegrity {
namespace {

// Settles the file with MuJoCo alone: keyframe "step", then steps until every body is slower than
// 1e-3 (m/s, rad/s) for 0.5 s, at most `seconds`. Returns the node sites' positions.
Positions SettleWithMujocoAlone(const std::string& path, int num_nodes, double seconds,
                                bool* at_rest) {
  char error[1000] = "";
  std::unique_ptr<mjModel, void (*)(mjModel*)> m(mj_loadXML(path.c_str(), nullptr, error,
                                                            sizeof error),
                                                 &mj_deleteModel);
  EXPECT_NE(m, nullptr) << error;
  if (m == nullptr) return {};
  std::unique_ptr<mjData, void (*)(mjData*)> d(mj_makeData(m.get()), &mj_deleteData);
  EXPECT_EQ(m->nkey, 1);
  mj_resetDataKeyframe(m.get(), d.get(), 0);
  int still = 0;
  *at_rest = false;
  const int needed = static_cast<int>(0.5 / m->opt.timestep);
  while (d->time < seconds) {
    mj_step(m.get(), d.get());
    double fastest = 0;
    for (int k = 0; k < m->nv; ++k) fastest = std::max(fastest, std::abs(d->qvel[k]));
    still = fastest < 1e-3 ? still + 1 : 0;
    if (still >= needed) {
      *at_rest = true;
      break;
    }
  }
  for (int w = 0; w < mjNWARNING; ++w) EXPECT_EQ(d->warning[w].number, 0) << "warning " << w;
  mj_forward(m.get(), d.get());
  Positions x(3, num_nodes);
  for (int i = 0; i < num_nodes; ++i) {
    const int site = mj_name2id(m.get(), mjOBJ_SITE, ("node" + std::to_string(i)).c_str());
    EXPECT_GE(site, 0);
    for (int k = 0; k < 3; ++k) x(k, i) = d->site_xpos[3 * site + k];
  }
  return x;
}

TEST(MjcfExport, LoadsInPlainMujocoAndSettlesWhereTheToolkitSimulationSettles) {
  const Structure ball = SixStrutBall({.rod_mass = 0.5});
  const Eigen::VectorXd forces = LoadForcesJson(
      std::string(TENSEGRITY_TEST_DATA_DIR) + "/simulate/standing_forces.json", ball.num_cables());
  MjcfExportOptions options;
  options.support_face = 0;
  const std::string xml = ExportMjcf(ball, forces, options);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("tensegrity_export_" + std::to_string(::getpid()) + ".xml")).string();
  std::ofstream(path) << xml;
  bool at_rest = false;
  const Positions plain = SettleWithMujocoAlone(path, ball.num_nodes(), 10.0, &at_rest);
  std::filesystem::remove(path);
  ASSERT_EQ(plain.cols(), ball.num_nodes());
  EXPECT_TRUE(at_rest);

  // The toolkit's simulation of the same robot: settled under the same actuation, held.
  StepSimulationOptions physics = options.physics;
  physics.ramp_time = 0;
  physics.time_limit = 3;
  const StepSimulationResult own = SimulateStep(ball, forces, forces, 0, physics);
  ASSERT_TRUE(own.valid()) << own.message;
  EXPECT_FALSE(own.tipped);
  EXPECT_LT((plain - own.final_positions).cwiseAbs().maxCoeff(), 2e-3);
  // Standing: the support face's nodes still on the ground.
  for (int node : ball.closed_faces()[0].nodes) EXPECT_LT(plain(2, node), 0.00635 + 2e-3);
}

TEST(MjcfExport, WritesTendonsActuatorsAndTheActuationKeyframe) {
  const Structure ball = SixStrutBall();
  Eigen::VectorXd forces = Eigen::VectorXd::Constant(ball.num_cables(), 3.0);
  const std::string xml = ExportMjcf(ball, forces);
  EXPECT_NE(xml.find("<spatial name=\"cable23\""), std::string::npos);
  EXPECT_NE(xml.find("<motor name=\"actuation0\" tendon=\"cable0\" gear=\"-1\""), std::string::npos);
  EXPECT_NE(xml.find("biasprm=\"153.45000000000002 -450 0\""), std::string::npos);  // k l0, -k
  EXPECT_NE(xml.find("<key name=\"step\" ctrl=\"3 3 "), std::string::npos);
  EXPECT_THROW(ExportMjcf(ball, Eigen::VectorXd::Zero(2)), std::invalid_argument);
  EXPECT_THROW(ExportMjcf(ball, forces, {.support_face = 9}), std::invalid_argument);
}

}  // namespace
}  // namespace tensegrity
