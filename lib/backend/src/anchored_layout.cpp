// Back end (internal): anchored unknown layout and edge assembly.
#include "anchored_layout.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <stdexcept>

namespace barymap::detail {

AnchoredLayout::AnchoredLayout(const PoseGraph& graph, int anchor_index) : anchor(anchor_index) {
  free_of_node.assign(graph.numNodes(), -1);
  for (int i = 0; i < graph.numNodes(); ++i)
    if (i != anchor) free_of_node[i] = num_free++;
  pair_of_edge.assign(graph.numEdges(), -1);
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const int a = free_of_node[edge.from], b = free_of_node[edge.to];
    if (a >= 0 && b >= 0) {
      pair_of_edge[e] = static_cast<int>(pairs.size());
      pairs.emplace_back(a, b);
    }
  }
}

RotationRows rotationRows(const Matrix6d& information) {
  const Eigen::Matrix3d omega_R = information.bottomRightCorner<3, 3>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(0.5 * (omega_R + omega_R.transpose()));
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);
  const double half_sum = 0.5 * lambda.sum();
  const double floor = 1e-6 * lambda.maxCoeff();
  RotationRows rows;
  rows.directions = eig.eigenvectors();
  for (int k = 0; k < 3; ++k) rows.weights[k] = std::max(half_sum - lambda[k], floor);
  return rows;
}

Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const RotationRows& rot) {
  const Eigen::Matrix3d& R = edge.T_from_to.linear();
  const Eigen::Vector3d& t = edge.T_from_to.translation();
  const double tau = translationWeight(edge);
  Eigen::Matrix<double, 8, 1> a;
  a << -1.0, -t, 1.0, 0.0, 0.0, 0.0;
  Eigen::Matrix<double, 8, 8> G = tau * a * a.transpose();
  for (int k = 0; k < 3; ++k) {
    a << 0.0, -(R * rot.directions.col(k)), 0.0, rot.directions.col(k);
    G.noalias() += rot.weights[k] * a * a.transpose();
  }
  return G;
}

std::vector<double> framePull(const PoseGraph& graph) {
  std::vector<double> pull(graph.numNodes(), 0.0);
  for (const Edge& e : graph.edges()) {
    const double p = translationWeight(e) * e.T_from_to.translation().squaredNorm();
    pull[e.from] += p;
    pull[e.to] += p;
  }
  return pull;
}

}  // namespace barymap::detail
