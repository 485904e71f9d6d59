// Benchmark: a nonlinear SE(3) pose-graph baseline with Ceres (Levenberg-Marquardt to
// convergence), the formulation of Ceres' own pose_graph_3d example.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <vector>

namespace barymap::bench {

using namespace barymap::backend;

struct CeresOutcome {
  std::vector<Eigen::Isometry3d> T_world_node;
  double seconds = 0.0;
  int iterations = 0;
  bool converged = false;
};

CeresOutcome solveWithCeres(const PoseGraph& graph, int anchor_index);

}  // namespace barymap::bench
