#include "optim/block_gauss_seidel.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "formfind/internal/format.h"
#include "formfind/statics.h"
#include "optim/rod_coordinates.h"

namespace tensegrity {
namespace {

// Per node: the cables at it that do not join it to the other end of its own rod (those keep
// their length), as (other node, cable) pairs in a compressed row layout, in cable order.
struct NodeCables {
  std::vector<int> begin;  // #nodes + 1
  std::vector<int> other, cable;
};

NodeCables BuildNodeCables(const Structure& structure) {
  NodeCables nc;
  const int n = structure.num_nodes();
  auto inner = [&](const Cable& c) {
    return structure.RodOfNode(c.node_a) == structure.RodOfNode(c.node_b);
  };
  std::vector<int> count(n, 0);
  for (const Cable& c : structure.cables()) {
    if (inner(c)) continue;
    ++count[c.node_a];
    ++count[c.node_b];
  }
  nc.begin.assign(n + 1, 0);
  for (int i = 0; i < n; ++i) nc.begin[i + 1] = nc.begin[i] + count[i];
  nc.other.resize(nc.begin[n]);
  nc.cable.resize(nc.begin[n]);
  std::vector<int> fill(nc.begin.begin(), nc.begin.end() - 1);
  for (int k = 0; k < structure.num_cables(); ++k) {
    const Cable& c = structure.cable(k);
    if (inner(c)) continue;
    nc.other[fill[c.node_a]] = c.node_b;
    nc.cable[fill[c.node_a]++] = k;
    nc.other[fill[c.node_b]] = c.node_a;
    nc.cable[fill[c.node_b]++] = k;
  }
  return nc;
}

// Per rod: its neighbouring rods and how many cables join them, sorted by rod.
std::vector<std::vector<std::pair<int, int>>> RodCouplings(const Structure& structure,
                                                           const NodeCables& nc) {
  std::vector<std::vector<std::pair<int, int>>> couplings(structure.num_rods());
  for (int r = 0; r < structure.num_rods(); ++r) {
    std::vector<int> others;
    const Rod& rod = structure.rod(r);
    for (int node : {rod.node_a, rod.node_b}) {
      for (int k = nc.begin[node]; k < nc.begin[node + 1]; ++k) {
        others.push_back(structure.RodOfNode(nc.other[k]));
      }
    }
    std::sort(others.begin(), others.end());
    for (std::size_t i = 0; i < others.size();) {
      std::size_t e = i;
      while (e < others.size() && others[e] == others[i]) ++e;
      couplings[r].push_back({others[i], static_cast<int>(e - i)});
      i = e;
    }
  }
  return couplings;
}

// Breadth-first order of the rods over the cable graph, each connected part from a
// pseudo-peripheral rod: the last one reached by a breadth-first search from its lowest rod.
std::vector<int> BreadthFirstRods(const std::vector<std::vector<std::pair<int, int>>>& couplings) {
  const int rods = static_cast<int>(couplings.size());
  std::vector<int> order, part;
  order.reserve(rods);
  std::vector<int> seen(rods, -1);  // the search that reached the rod: 2p (first), 2p + 1
  auto search = [&](int root, int mark, std::vector<int>* out) {
    out->clear();
    seen[root] = mark;
    out->push_back(root);
    for (std::size_t head = 0; head < out->size(); ++head) {
      for (const auto& [q, count] : couplings[(*out)[head]]) {
        if (seen[q] != mark) {
          seen[q] = mark;
          out->push_back(q);
        }
      }
    }
  };
  int parts = 0;
  for (int root = 0; root < rods; ++root) {
    if (seen[root] >= 0) continue;
    search(root, 2 * parts, &part);
    search(part.back(), 2 * parts + 1, &part);
    order.insert(order.end(), part.begin(), part.end());
    ++parts;
  }
  return order;
}

}  // namespace

int RodGraphDepth(const Structure& structure) {
  const NodeCables nc = BuildNodeCables(structure);
  const auto couplings = RodCouplings(structure, nc);
  const std::vector<int> order = BreadthFirstRods(couplings);
  // The order lists each part from its pseudo-peripheral rod; the layers follow from it.
  std::vector<int> depth(structure.num_rods(), -1);
  int deepest = 0;
  for (int r : order) {
    if (depth[r] < 0) depth[r] = 0;
    deepest = std::max(deepest, depth[r]);
    for (const auto& [q, count] : couplings[r]) {
      if (depth[q] < 0) depth[q] = depth[r] + 1;
    }
  }
  return deepest;
}

bool BlockGaussSeidelOptions::IsValid(std::string* why) const {
  return internal::FieldChecks()
      .AtLeast("max_sweeps", max_sweeps, 0)
      .Check(std::isfinite(residual_tolerance) && residual_tolerance >= 0, "residual_tolerance",
             residual_tolerance, "N", "finite and >= 0")
      .AtLeast("local_steps", local_steps, 1)
      .AtLeast("max_block_rods", max_block_rods, 1)
      .Check(strong_coupling > 0 && strong_coupling <= 1, "strong_coupling", strong_coupling, "",
             "in (0, 1]")
      .Positive("max_step", max_step, "")
      .Passed(why);
}

std::vector<std::vector<int>> GaussSeidelBlocks(const Structure& structure,
                                                const BlockGaussSeidelOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("block Gauss-Seidel: " + why);
  const NodeCables nc = BuildNodeCables(structure);
  const auto couplings = RodCouplings(structure, nc);
  const std::vector<int> order = BreadthFirstRods(couplings);
  const int rods = structure.num_rods();
  std::vector<int> most(rods, 0);
  for (int r = 0; r < rods; ++r) {
    for (const auto& [q, count] : couplings[r]) most[r] = std::max(most[r], count);
  }
  // Aggregates grown breadth-first over the strong pairs from each unassigned rod in order.
  std::vector<std::vector<int>> blocks;
  std::vector<int> block_of(rods, -1);
  for (int root : order) {
    if (block_of[root] >= 0) continue;
    const int b = static_cast<int>(blocks.size());
    blocks.push_back({root});
    block_of[root] = b;
    std::vector<int>& block = blocks.back();
    for (std::size_t head = 0; head < block.size(); ++head) {
      const int p = block[head];
      for (const auto& [q, count] : couplings[p]) {
        if (static_cast<int>(block.size()) >= options.max_block_rods) break;
        if (block_of[q] >= 0) continue;
        if (count >= options.strong_coupling * std::max(most[p], most[q])) {
          block_of[q] = b;
          block.push_back(q);
        }
      }
    }
  }
  return blocks;
}

BlockGaussSeidelResult RelaxByBlockGaussSeidel(const Structure& structure,
                                               const Eigen::VectorXd& actuation,
                                               const Positions& start,
                                               const BlockGaussSeidelOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("block Gauss-Seidel: " + why);
  if (start.rows() != 3 || start.cols() != structure.num_nodes() ||
      actuation.size() != structure.num_cables()) {
    throw std::invalid_argument("block Gauss-Seidel: start must be 3 × " +
                                std::to_string(structure.num_nodes()) + " and actuation have " +
                                std::to_string(structure.num_cables()) + " entries");
  }
  const NodeCables nc = BuildNodeCables(structure);
  const std::vector<std::vector<int>> blocks = GaussSeidelBlocks(structure, options);
  RodConfiguration configuration = RodConfigurationFromPositions(structure, start);
  Positions positions = NodePositions(structure, configuration);

  std::size_t largest_block = 1;
  for (const auto& block : blocks) largest_block = std::max(largest_block, block.size());
  const int max_nodes = 2 * static_cast<int>(largest_block), max_dim = 5 * static_cast<int>(largest_block);
  // Scratch, sized once for the largest block.
  Eigen::MatrixXd kj(max_dim, max_dim);
  Eigen::MatrixXd hess(max_dim, max_dim), coupling(6, max_dim), jc(max_dim, 6);
  Eigen::MatrixXd rigid(6, max_dim);  // [T; W]: the block's best-fit rigid motion per δ
  Eigen::VectorXd gx(3 * max_nodes), g(max_dim), delta(max_dim);
  Eigen::Matrix3Xd x(3, max_nodes), tx(3, max_nodes);
  Eigen::Matrix3Xd tc(3, largest_block), tu(3, largest_block);
  std::vector<Eigen::Matrix<double, 3, 2>> bases(largest_block);
  std::vector<Eigen::Matrix<double, 6, 5>> rod_jac(largest_block);
  Eigen::LLT<Eigen::MatrixXd> llt(max_dim);

  std::vector<int> local_of_node(structure.num_nodes(), -1);
  // The unvisited rods' stored positions lag by the pending motion x ↦ pending_r x + pending_t.
  std::vector<char> visited(structure.num_rods(), 0);
  Eigen::Matrix3d pending_r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d pending_t = Eigen::Vector3d::Zero();
  long front = 0;  // cables between visited and unvisited rods
  auto skew = [](const Eigen::Vector3d& v) {
    Eigen::Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
  };
  auto rotation = [](const Eigen::Vector3d& w) -> Eigen::Matrix3d {
    const double angle = w.norm();
    if (!(angle > 0)) return Eigen::Matrix3d::Identity();
    return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  };
  // A cable at the block: block node j to block node o, or to the outside node `node`, fixed or
  // (carried) following the block's rigid motion.
  struct Link {
    int j, o, node, cable;
    bool follower;
  };
  std::vector<Link> links;

  auto relax_block = [&](const std::vector<int>& block) {
    const int m = static_cast<int>(block.size());
    const int nn = 2 * m, nd = 5 * m;
    for (int i = 0; i < m; ++i) {
      const int r = block[i];
      const Rod& rod = structure.rod(r);
      local_of_node[rod.node_a] = 2 * i;
      local_of_node[rod.node_b] = 2 * i + 1;
      // Catch up with the motion carried so far.
      const double h = 0.5 * rod.length;
      configuration.centers.col(r) = pending_r * configuration.centers.col(r) + pending_t;
      configuration.directions.col(r) = (pending_r * configuration.directions.col(r)).normalized();
      positions.col(rod.node_a) = configuration.centers.col(r) - h * configuration.directions.col(r);
      positions.col(rod.node_b) = configuration.centers.col(r) + h * configuration.directions.col(r);
    }
    // The block separates the visited rods from the rest when every front cable is at it.
    links.clear();
    long to_visited = 0;
    for (int j = 0; j < nn; ++j) {
      const Rod& rod = structure.rod(block[j / 2]);
      const int node = j % 2 == 0 ? rod.node_a : rod.node_b;
      for (int k = nc.begin[node]; k < nc.begin[node + 1]; ++k) {
        const int o = local_of_node[nc.other[k]];
        if (o >= 0 && o < j) continue;  // an inner cable, taken once at its lower end
        const bool outside_visited = o < 0 && visited[structure.RodOfNode(nc.other[k])];
        to_visited += outside_visited ? 1 : 0;
        links.push_back({j, o, nc.other[k], nc.cable[k], o < 0 && !outside_visited});
      }
    }
    const bool carry = options.carry && front == to_visited;
    bool any_follower = false;
    for (Link& l : links) {
      l.follower = l.follower && carry;
      any_follower = any_follower || l.follower;
    }
    // Where an outside node is now: an unvisited one lags by the pending motion.
    auto outside = [&](const Link& l) -> Eigen::Vector3d {
      const Eigen::Vector3d stored = positions.col(l.node);
      return visited[structure.RodOfNode(l.node)] ? stored
                                                  : Eigen::Vector3d(pending_r * stored + pending_t);
    };
    // The block's energy with its nodes at `nodes` and the followers moved by y ↦ centre + shift
    // + rot (y − centre).
    auto block_energy = [&](const Eigen::Matrix3Xd& nodes, const Eigen::Vector3d& centre,
                            const Eigen::Vector3d& shift, const Eigen::Matrix3d& rot) {
      double energy = 0;
      for (const Link& l : links) {
        Eigen::Vector3d other;
        if (l.o >= 0) {
          other = nodes.col(l.o);
        } else {
          other = outside(l);
          if (l.follower) other = centre + shift + rot * (other - centre);
        }
        const Cable& cable = structure.cable(l.cable);
        const double length = (nodes.col(l.j) - other).norm();
        const double taut = std::max(length - cable.rest_length, 0.0);
        energy += actuation[l.cable] * length + 0.5 * cable.stiffness * taut * taut;
      }
      return energy;
    };

    for (int step = 0; step < options.local_steps; ++step) {
      for (int j = 0; j < nn; ++j) {
        const Rod& rod = structure.rod(block[j / 2]);
        x.col(j) = positions.col(j % 2 == 0 ? rod.node_a : rod.node_b);
      }
      // Node a = c − h u, node b = c + h u, du = B dξ: dx = J δ, per rod a 6 × 5 block.
      for (int i = 0; i < m; ++i) {
        const double h = 0.5 * structure.rod(block[i]).length;
        bases[i] = TangentBasis(configuration.directions.col(block[i]));
        rod_jac[i].setZero();
        rod_jac[i].block<3, 3>(0, 0).setIdentity();
        rod_jac[i].block<3, 3>(3, 0).setIdentity();
        rod_jac[i].block<3, 2>(0, 3) = -h * bases[i];
        rod_jac[i].block<3, 2>(3, 3) = h * bases[i];
      }
      // The best-fit rigid motion of the block's nodes (least squares), linear in δ: shift
      // T δ, rotation vector W δ about the centroid.
      const Eigen::Vector3d centre = x.leftCols(nn).rowwise().mean();
      auto rig = rigid.leftCols(nd);
      if (any_follower) {
        rig.setZero();
        Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
        for (int j = 0; j < nn; ++j) {
          const Eigen::Vector3d rj = x.col(j) - centre;
          inertia += rj.squaredNorm() * Eigen::Matrix3d::Identity() - rj * rj.transpose();
          const auto node_jac = rod_jac[j / 2].middleRows<3>(3 * (j % 2));
          rig.block(0, 5 * (j / 2), 3, 5) += node_jac / nn;
          rig.block(3, 5 * (j / 2), 3, 5) += skew(rj) * node_jac;
        }
        // A single rod's spin about its own axis is not fitted (no node moves with it).
        inertia.diagonal().array() += 1e-9 * inertia.trace() + 1e-300;
        const Eigen::Matrix3d inverse = inertia.inverse();
        for (int i = 0; i < m; ++i) {
          const Eigen::Matrix<double, 3, 5> fitted = inverse * rig.block<3, 5>(3, 5 * i);
          rig.block<3, 5>(3, 5 * i) = fitted;
        }
      }
      // Reduced gradient and Hessian, link by link in 5 × 5 rod blocks: a cable whose ends
      // move by dx_j − dx_o (J_j − J_o) δ adds its force and stiffness K; a follower moves by
      // M Q δ, M = [I, −[y − centre]×], Q = [T; W], collected as C = Σ J_jᵀ K M, A6 = Σ Mᵀ K M.
      auto g_nodes = gx.head(3 * nn);
      auto gr = g.head(nd);
      auto hr = hess.topLeftCorner(nd, nd);
      auto jcr = jc.topRows(nd);
      g_nodes.setZero();
      hr.setZero();
      if (any_follower) jcr.setZero();
      Eigen::Matrix<double, 6, 6> a6 = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g6 = Eigen::Matrix<double, 6, 1>::Zero();
      for (const Link& l : links) {
        const Eigen::Vector3d other = l.o >= 0 ? Eigen::Vector3d(x.col(l.o)) : outside(l);
        const Eigen::Vector3d d = x.col(l.j) - other;
        const double length = d.norm();
        if (!(length > 0)) continue;
        const Cable& cable = structure.cable(l.cable);
        const double tension = CableTension(cable, length, actuation[l.cable]);
        const Eigen::Vector3d n = d / length;
        const double axial = length > cable.rest_length ? cable.stiffness : 0.0;
        Eigen::Matrix3d kc = (axial - tension / length) * n * n.transpose();
        kc.diagonal().array() += tension / length;
        const Eigen::Vector3d gc = tension * n;
        const int i = l.j / 2;
        const Eigen::Matrix<double, 3, 5> jj = rod_jac[i].middleRows<3>(3 * (l.j % 2));
        const Eigen::Matrix<double, 5, 3> jk = jj.transpose() * kc;
        g_nodes.segment<3>(3 * l.j) += gc;
        hr.block<5, 5>(5 * i, 5 * i).noalias() += jk * jj;
        if (l.o >= 0) {
          const int io = l.o / 2;
          const Eigen::Matrix<double, 3, 5> jo = rod_jac[io].middleRows<3>(3 * (l.o % 2));
          const Eigen::Matrix<double, 5, 3> ok = jo.transpose() * kc;
          g_nodes.segment<3>(3 * l.o) -= gc;
          hr.block<5, 5>(5 * io, 5 * io).noalias() += ok * jo;
          const Eigen::Matrix<double, 5, 5> cross = jk * jo;
          hr.block<5, 5>(5 * i, 5 * io) -= cross;
          hr.block<5, 5>(5 * io, 5 * i) -= cross.transpose();
        } else if (l.follower) {
          Eigen::Matrix<double, 3, 6> mf;
          mf.leftCols<3>().setIdentity();
          mf.rightCols<3>() = -skew(other - centre);
          const Eigen::Matrix<double, 3, 6> kmf = kc * mf;
          jcr.middleRows<5>(5 * i).noalias() += jj.transpose() * kmf;
          a6.noalias() += mf.transpose() * kmf;
          g6.noalias() += mf.transpose() * gc;
        }
      }
      for (int i = 0; i < m; ++i) {
        gr.segment<5>(5 * i).noalias() = rod_jac[i].transpose() * g_nodes.segment<6>(6 * i);
      }
      if (any_follower) {
        gr.noalias() -= rig.transpose().lazyProduct(g6);
        auto cross = kj.topLeftCorner(nd, nd);
        // Small products: coefficient-wise (no packing for a blocked product).
        cross.noalias() = jcr.lazyProduct(rig);
        hr -= cross;
        hr -= cross.transpose();
        auto a6q = coupling.topLeftCorner(6, nd);
        a6q.noalias() = a6.lazyProduct(rig);
        hr.noalias() += rig.transpose().lazyProduct(a6q);
      }
      // The sphere constraint's curvature: −(u · ∂E/∂u) on each direction block.
      for (int i = 0; i < m; ++i) {
        const double h = 0.5 * structure.rod(block[i]).length;
        const Eigen::Vector3d u = configuration.directions.col(block[i]);
        const double sphere = h * u.dot(g_nodes.segment<3>(6 * i + 3) - g_nodes.segment<3>(6 * i));
        hr(5 * i + 3, 5 * i + 3) -= sphere;
        hr(5 * i + 4, 5 * i + 4) -= sphere;
      }
      const double scale = std::max(hr.diagonal().cwiseAbs().maxCoeff(), 1e-300);
      if (!(gr.norm() > 1e-14 * scale)) break;
      // Damped Cholesky: undamped first, then 1e-8 × the largest diagonal, ×10.
      double shift = 0;
      bool factored = false;
      for (;;) {
        llt.compute(hr);
        if (llt.info() == Eigen::Success) {
          factored = true;
          break;
        }
        const double next = shift == 0 ? 1e-8 * scale : 10 * shift;
        if (next > 1e10 * scale) break;
        hr.diagonal().array() += next - shift;
        shift = next;
      }
      if (!factored) break;
      auto dr = delta.head(nd);
      dr = gr;
      llt.solveInPlace(dr);
      dr = -dr;
      double largest = 0;
      for (int i = 0; i < m; ++i) {
        largest = std::max(largest, dr.segment<3>(5 * i).norm() / structure.rod(block[i]).length);
        largest = std::max(largest, dr.segment<2>(5 * i + 3).norm());
      }
      if (!std::isfinite(largest)) break;
      if (largest > options.max_step) dr *= options.max_step / largest;
      const double slope = gr.dot(dr);
      if (!(slope < 0)) break;
      const double energy =
          block_energy(x, centre, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
      Eigen::Vector3d tau = Eigen::Vector3d::Zero(), omega = Eigen::Vector3d::Zero();
      if (any_follower) {
        tau = rig.topRows<3>() * dr;
        omega = rig.bottomRows<3>() * dr;
      }
      // Armijo backtracking on the block's energy (the followers moved exactly, by a rotation).
      bool accepted = false;
      double alpha = 1;
      Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
      for (int k = 0; k < 20 && !accepted; ++k, alpha *= 0.5) {
        for (int i = 0; i < m; ++i) {
          const double h = 0.5 * structure.rod(block[i]).length;
          tc.col(i) = configuration.centers.col(block[i]) + alpha * dr.segment<3>(5 * i);
          tu.col(i) = (configuration.directions.col(block[i]) +
                       alpha * bases[i] * dr.segment<2>(5 * i + 3)).normalized();
          tx.col(2 * i) = tc.col(i) - h * tu.col(i);
          tx.col(2 * i + 1) = tc.col(i) + h * tu.col(i);
        }
        rot = rotation(alpha * omega);
        accepted = block_energy(tx, centre, alpha * tau, rot) <= energy + 1e-4 * alpha * slope;
        if (accepted) break;
      }
      if (!accepted) break;
      for (int i = 0; i < m; ++i) {
        const Rod& rod = structure.rod(block[i]);
        configuration.centers.col(block[i]) = tc.col(i);
        configuration.directions.col(block[i]) = tu.col(i);
        positions.col(rod.node_a) = tx.col(2 * i);
        positions.col(rod.node_b) = tx.col(2 * i + 1);
      }
      if (any_follower) {
        // pending ← (y ↦ centre + ατ + rot (y − centre)) ∘ pending.
        pending_t = rot * (pending_t - centre) + centre + alpha * tau;
        pending_r = rot * pending_r;
      }
    }
    // The block joins the visited rods: its cables to them leave the front, the others enter.
    for (const Link& l : links) {
      if (l.o >= 0) continue;
      front += visited[structure.RodOfNode(l.node)] ? -1 : 1;
    }
    for (int i = 0; i < m; ++i) {
      visited[block[i]] = 1;
      local_of_node[structure.rod(block[i]).node_a] = -1;
      local_of_node[structure.rod(block[i]).node_b] = -1;
    }
  };
  auto begin_pass = [&] {
    std::fill(visited.begin(), visited.end(), 0);
    pending_r.setIdentity();
    pending_t.setZero();
    front = 0;
  };

  BlockGaussSeidelResult result;
  result.blocks = static_cast<int>(blocks.size());
  Positions node_gradient;
  auto measure = [&] {
    result.energy = EnergyAndNodeGradient(structure, actuation, positions, &node_gradient);
    result.residual = MaxResidualFromNodeGradient(structure, configuration, node_gradient);
  };
  measure();
  while (result.sweeps < options.max_sweeps &&
         !(options.residual_tolerance > 0 && result.residual <= options.residual_tolerance) &&
         std::isfinite(result.energy)) {
    begin_pass();
    for (const auto& block : blocks) relax_block(block);
    begin_pass();
    for (auto it = blocks.rbegin(); it != blocks.rend(); ++it) relax_block(*it);
    ++result.sweeps;
    measure();
  }
  result.positions = std::move(positions);
  return result;
}

}  // namespace tensegrity
