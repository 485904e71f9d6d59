// Back end: SE(3) helpers and the GTSAM-convention objective.
#include <barymap/backend/se3.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace barymap::backend {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return S;
}

Eigen::Matrix3d expSO3(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  if (theta < 1e-12) return Eigen::Matrix3d::Identity() + skew(omega);
  return Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
}

Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  // Through the quaternion: stable near 0 and near pi.
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  if (s < 1e-12) return 2.0 * q.vec();
  const double theta = 2.0 * std::atan2(s, q.w());
  return theta / s * q.vec();
}

namespace {
// Coefficients of V(omega) = I + a W + b W^2 and its inverse I - W/2 + c W^2, W = skew(omega).
void leftJacobianCoefficients(double theta, double& a, double& b, double& c) {
  if (theta < 1e-5) {
    const double t2 = theta * theta;
    a = 0.5 - t2 / 24.0;
    b = 1.0 / 6.0 - t2 / 120.0;
    c = 1.0 / 12.0 + t2 / 720.0;
    return;
  }
  const double t2 = theta * theta;
  a = (1.0 - std::cos(theta)) / t2;
  b = (theta - std::sin(theta)) / (t2 * theta);
  c = (1.0 - theta * std::sin(theta) / (2.0 * (1.0 - std::cos(theta)))) / t2;
}
}  // namespace

Vector6d logSE3(const Eigen::Isometry3d& T) {
  // omega from the quaternion as in logSO3; V^-1's coefficient c from the same half angle:
  // sin(theta) = 2 s w and 1 - cos(theta) = 2 s^2 (s = |q.vec|, w = q.w, |q| = 1), so
  // c = (1 - theta sin(theta) / (2 (1 - cos(theta)))) / theta^2 = (1 - theta w / (2 s)) / theta^2.
  Eigen::Quaterniond q(T.linear());
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  Eigen::Vector3d omega;
  double c;
  if (s < 1e-12) {
    omega = 2.0 * q.vec();
    c = 1.0 / 12.0;
  } else {
    const double theta = 2.0 * std::atan2(s, q.w());
    omega = theta / s * q.vec();
    const double t2 = theta * theta;
    c = theta < 1e-5 ? 1.0 / 12.0 + t2 / 720.0 : (1.0 - theta * q.w() / (2.0 * s)) / t2;
  }
  // V^-1 t = t - omega x t / 2 + c omega x (omega x t)
  const Eigen::Vector3d& t = T.translation();
  const Eigen::Vector3d wt = omega.cross(t);
  Vector6d xi;
  xi.head<3>() = t - 0.5 * wt + c * omega.cross(wt);
  xi.tail<3>() = omega;
  return xi;
}

Eigen::Isometry3d expSE3(const Vector6d& xi) {
  const Eigen::Vector3d omega = xi.tail<3>();
  double a, b, c;
  leftJacobianCoefficients(omega.norm(), a, b, c);
  const Eigen::Matrix3d W = skew(omega);
  const Eigen::Matrix3d V = Eigen::Matrix3d::Identity() + a * W + b * W * W;
  return makeIsometry(expSO3(omega), V * xi.head<3>());
}

Matrix6d adjoint(const Eigen::Isometry3d& T) {
  Matrix6d Ad = Matrix6d::Zero();
  const Eigen::Matrix3d R = T.linear();
  Ad.topLeftCorner<3, 3>() = R;
  Ad.topRightCorner<3, 3>() = skew(T.translation()) * R;
  Ad.bottomRightCorner<3, 3>() = R;
  return Ad;
}

Eigen::Isometry3d interpolatePose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(a.linear()).slerp(s, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  T.translation() = (1 - s) * a.translation() + s * b.translation();
  return T;
}

Eigen::Isometry3d makeIsometry(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Vector6d edgeResidual(const Edge& edge, const Eigen::Isometry3d& T_world_i, const Eigen::Isometry3d& T_world_j) {
  // T_ij^-1 T_i^-1 T_j without forming the inverses: R = R_ij^T R_i^T R_j,
  // t = R_ij^T (R_i^T (t_j - t_i) - t_ij).
  const Eigen::Matrix3d& R_ij = edge.T_from_to.linear();
  const Eigen::Matrix3d Ri_T_Rj = T_world_i.linear().transpose() * T_world_j.linear();
  Eigen::Isometry3d E;
  E.linear().noalias() = R_ij.transpose() * Ri_T_Rj;
  E.translation().noalias() =
      R_ij.transpose() * (T_world_i.linear().transpose() * (T_world_j.translation() - T_world_i.translation()) -
                          edge.T_from_to.translation());
  E.makeAffine();
  return logSE3(E);
}

ObjectiveStats objectiveStats(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes) {
  // Two partial sums over the halves of the edges, combined in a fixed order (one level of
  // pairwise summation).
  struct Partial {
    double objective = 0.0, max_edge_cost = 0.0, sum_t2 = 0.0, sum_r2 = 0.0;
  } half[2];
  const int mid = graph.numEdges() / 2;
  for (int k = 0; k < graph.numEdges(); ++k) {
    Partial& p = half[k < mid ? 0 : 1];
    const Edge& e = graph.edges()[k];
    const Vector6d r = edgeResidual(e, T_world_nodes[e.from], T_world_nodes[e.to]);
    const double cost = 0.5 * r.dot(e.information * r);
    p.objective += cost;
    p.max_edge_cost = std::max(p.max_edge_cost, cost);
    p.sum_t2 += r.head<3>().squaredNorm();
    p.sum_r2 += r.tail<3>().squaredNorm();
  }
  ObjectiveStats stats;
  stats.objective = half[0].objective + half[1].objective;
  stats.max_edge_cost = std::max(half[0].max_edge_cost, half[1].max_edge_cost);
  if (graph.numEdges() > 0) {
    stats.rms_translation = std::sqrt((half[0].sum_t2 + half[1].sum_t2) / graph.numEdges());
    stats.rms_rotation = std::sqrt((half[0].sum_r2 + half[1].sum_r2) / graph.numEdges());
  }
  return stats;
}

double objective(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes) {
  return objectiveStats(graph, T_world_nodes).objective;
}

}  // namespace barymap::backend
