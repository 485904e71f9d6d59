// Back end (internal): an edge's normal-equation blocks (see edge_normals.hpp).
#include "edge_normals.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>

namespace barymap::backend::detail {

RotationRows rotationRows(const Matrix6d& information) {
  const Eigen::Matrix3d omega_R =
      0.5 * (information.bottomRightCorner<3, 3>() + information.bottomRightCorner<3, 3>().transpose());
  // Closed form when Omega_R is positive definite and every weight is above the floor
  // (1e-6 lambda_max <= 1e-6 tr): then nothing is clamped and W is exactly the eigen sum.
  const double trace = omega_R.trace();
  RotationRows rows;
  rows.W = 0.5 * trace * Eigen::Matrix3d::Identity() - omega_R;
  if (Eigen::LLT<Eigen::Matrix3d>(omega_R).info() == Eigen::Success &&
      Eigen::LLT<Eigen::Matrix3d>(rows.W - 1e-6 * trace * Eigen::Matrix3d::Identity()).info() == Eigen::Success) {
    return rows;
  }
  // Otherwise the eigen decomposition, by the iterative solver: the closed-form one loses ~1e-8
  // relative on spectra spread as these (a floored weight means one eigenvalue dominates).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(omega_R);
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);
  const double half_sum = 0.5 * lambda.sum();
  const double floor = 1e-6 * lambda.maxCoeff();
  Eigen::Vector3d w;
  for (int k = 0; k < 3; ++k) w[k] = std::max(half_sum - lambda[k], floor);
  rows.W = eig.eigenvectors() * w.asDiagonal() * eig.eigenvectors().transpose();
  return rows;
}

Eigen::Matrix<double, 6, 6> rotationEdgeNormal(const Eigen::Matrix3d& R, const RotationRows& rot) {
  // Rows a_k = [-R v_k; v_k] weighted w_k: sum_k w_k a_k a_k^T.
  const Eigen::Matrix3d RW = R * rot.W;
  Eigen::Matrix<double, 6, 6> G;
  G.topLeftCorner<3, 3>().noalias() = RW * R.transpose();
  G.topRightCorner<3, 3>() = -RW;
  G.bottomLeftCorner<3, 3>() = -RW.transpose();
  G.bottomRightCorner<3, 3>() = rot.W;
  return G;
}

Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const RotationRows& rot) {
  return jointEdgeNormal(edge, rotationEdgeNormal(edge.T_from_to.linear(), rot));
}

Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const Eigen::Matrix<double, 6, 6>& Gr) {
  const Eigen::Vector3d& t = edge.T_from_to.translation();
  const double tau = translationWeight(edge);
  Eigen::Matrix<double, 8, 1> a;
  a << -1.0, -t, 1.0, 0.0, 0.0, 0.0;
  Eigen::Matrix<double, 8, 8> G = tau * a * a.transpose();
  // The rotation rows act on [m_ix, m_iy, m_iz] (1..3) and [m_jx, m_jy, m_jz] (5..7).
  const int at[2] = {1, 5};
  for (int u = 0; u < 2; ++u)
    for (int v = 0; v < 2; ++v) G.block<3, 3>(at[u], at[v]) += Gr.block<3, 3>(3 * u, 3 * v);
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

void addRotatedPositionRows(const PoseGraph& graph, const AnchoredLayout& layout, const std::vector<Eigen::Matrix3d>& R,
                            BlockSystem& system) {
  const Eigen::Vector3d x_anchor = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 6, 6> G;
  Eigen::Matrix<double, 6, 1> g;
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const Eigen::Matrix3d& Ri = R[edge.from];
    const Eigen::Vector3d d = Ri * edge.T_from_to.translation();
    const Eigen::Matrix3d W = Ri * edge.information.topLeftCorner<3, 3>() * Ri.transpose();
    G << W, -W, -W, W;
    g << -W * d, W * d;
    addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, x_anchor);
  }
}

}  // namespace barymap::backend::detail
