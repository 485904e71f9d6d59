// Simulation: synthetic multi-lap pose graphs.
#include <barymap/sim/pose_graph_sim.hpp>

#include <barymap/backend/se3.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_map>

namespace barymap::sim {

using namespace barymap::backend;

namespace {
Eigen::Matrix3d randomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized().toRotationMatrix();
}

std::int64_t cellKey(const Eigen::Vector3d& p, double cell) {
  const auto c = [&](double v) { return static_cast<std::int64_t>(std::floor(v / cell)) & 0x1FFFFF; };
  return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
}
}  // namespace

SimulatedPoseGraph simulatePoseGraph(const PoseGraphSimOptions& o) {
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  SimulatedPoseGraph out;
  const int n = o.num_poses;
  out.truth.resize(n);
  // Poses along a circle of `laps` turns, facing along the path, with a vertical wobble and a
  // slowly varying roll/pitch so that rotations are fully 3D.
  for (int k = 0; k < n; ++k) {
    const double s = 2.0 * M_PI * o.laps * k / std::max(1, n - 1);
    // Lap-periodic shape, each lap 0.4 m further out: laps pass close to each other everywhere.
    const double lap = std::floor(s / (2.0 * M_PI));
    const double r = o.lap_radius * (1.0 + 0.15 * std::sin(2.0 * s)) + 0.4 * lap;
    const Eigen::Vector3d p(r * std::cos(s), r * std::sin(s), o.height_wobble * std::sin(3.0 * s));
    Eigen::Matrix3d R = (Eigen::AngleAxisd(s + M_PI / 2, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(0.1 * std::sin(2.0 * s), Eigen::Vector3d::UnitY()) *
                         Eigen::AngleAxisd(0.1 * std::cos(5.0 * s), Eigen::Vector3d::UnitX()))
                            .toRotationMatrix();
    if (o.random_orientations) R = randomRotation(rng);
    out.truth[k] = makeIsometry(R, p);
  }
  auto measure = [&](int i, int j) {
    const Eigen::Isometry3d T_true = out.truth[i].inverse() * out.truth[j];
    Vector6d xi;
    for (int a = 0; a < 3; ++a) xi[a] = o.sigma_translation * gauss(rng);
    for (int a = 3; a < 6; ++a) xi[a] = o.sigma_rotation * gauss(rng);
    return Eigen::Isometry3d(T_true * expSE3(xi));
  };
  Matrix6d info = Matrix6d::Zero();
  for (int a = 0; a < 3; ++a)
    info(a, a) = o.sigma_translation > 0 ? 1.0 / (o.sigma_translation * o.sigma_translation) : 1e6;
  for (int a = 3; a < 6; ++a) info(a, a) = o.sigma_rotation > 0 ? 1.0 / (o.sigma_rotation * o.sigma_rotation) : 1e6;

  std::vector<std::pair<int, int>> pairs;
  for (int k = 0; k + 1 < n; ++k) pairs.emplace_back(k, k + 1);
  out.odometry_edges = n - 1;
  // Loop candidates from a spatial hash of cell size loop_radius over the poses seen so far.
  std::unordered_multimap<std::int64_t, int> grid;
  grid.reserve(static_cast<size_t>(n));
  const double cell = o.loop_radius;
  for (int k = 0; k < n; ++k) {
    int found = 0;
    const Eigen::Vector3d& p = out.truth[k].translation();
    for (int dx = -1; dx <= 1 && found < o.max_loops_per_pose; ++dx)
      for (int dy = -1; dy <= 1 && found < o.max_loops_per_pose; ++dy)
        for (int dz = -1; dz <= 1 && found < o.max_loops_per_pose; ++dz) {
          const auto range = grid.equal_range(cellKey(p + cell * Eigen::Vector3d(dx, dy, dz), cell));
          for (auto it = range.first; it != range.second && found < o.max_loops_per_pose; ++it) {
            const int j = it->second;
            if (k - j >= o.loop_min_gap && (out.truth[j].translation() - p).norm() < o.loop_radius) {
              pairs.emplace_back(j, k);
              ++found;
            }
          }
        }
    out.loop_edges += found;
    // Only every 5th pose enters the hash: loop edges spread along the earlier laps.
    if (k % 5 == 0) grid.emplace(cellKey(p, cell), k);
  }
  std::vector<Eigen::Isometry3d> measured(pairs.size());
  for (size_t e = 0; e < pairs.size(); ++e) measured[e] = measure(pairs[e].first, pairs[e].second);
  // Vertices at dead reckoning: the first pose at the truth, the rest by composing odometry.
  Eigen::Isometry3d T = out.truth[0];
  out.graph.addNode(0, T);
  for (int k = 1; k < n; ++k) {
    T = T * measured[k - 1];
    out.graph.addNode(k, T);
  }
  for (size_t e = 0; e < pairs.size(); ++e)
    out.graph.addEdge(pairs[e].first, pairs[e].second, measured[e], info,
                      e < static_cast<size_t>(out.odometry_edges) ? EdgeKind::Odometry : EdgeKind::Loop);
  return out;
}

}  // namespace barymap::sim

namespace barymap::sim {

PoseGraph injectFalseLoops(const PoseGraph& graph, double fraction, std::uint32_t seed, std::vector<int>& false_edges,
                           int min_gap) {
  std::mt19937 rng(seed);
  std::vector<int> loops;
  for (int e = 0; e < graph.numEdges(); ++e)
    if (std::abs(graph.edges()[e].from - graph.edges()[e].to) != 1) loops.push_back(e);
  std::shuffle(loops.begin(), loops.end(), rng);
  const size_t count = static_cast<size_t>(std::round(fraction * loops.size()));
  std::vector<char> replace(graph.numEdges(), 0);
  for (size_t k = 0; k < count; ++k) replace[loops[k]] = 1;
  std::uniform_int_distribution<int> node(0, graph.numNodes() - 1);
  PoseGraph out;
  for (const Node& n : graph.nodes()) out.addNode(n.id, n.T_world_node);
  false_edges.clear();
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    int a = edge.from, b = edge.to;
    if (replace[e]) {
      do {
        a = node(rng);
        b = node(rng);
      } while (std::abs(a - b) < min_gap);
      false_edges.push_back(out.numEdges());
    }
    out.addEdge(graph.nodes()[a].id, graph.nodes()[b].id, edge.T_from_to, edge.information,
                replace[e] ? EdgeKind::Loop : edge.kind);
  }
  return out;
}

}  // namespace barymap::sim
