// Back end: SE(3) helpers and the GTSAM-convention objective.
#include <barymap/backend/se3.hpp>

#include "solvers.hpp"
#include "threads.hpp"

#include <cmath>
#include <limits>

namespace barymap {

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
  const Eigen::Vector3d omega = logSO3(T.linear());
  double a, b, c;
  leftJacobianCoefficients(omega.norm(), a, b, c);
  const Eigen::Matrix3d W = skew(omega);
  const Eigen::Matrix3d V_inv = Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
  Vector6d xi;
  xi.head<3>() = V_inv * T.translation();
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

Eigen::Isometry3d makeIsometry(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Vector6d edgeResidual(const Edge& edge, const Eigen::Isometry3d& T_world_i,
                      const Eigen::Isometry3d& T_world_j) {
  return logSE3(edge.T_from_to.inverse() * T_world_i.inverse() * T_world_j);
}

ObjectiveStats objectiveStats(const PoseGraph& graph,
                              const std::vector<Eigen::Isometry3d>& T_world_nodes) {
  return detail::objectiveStats(graph, T_world_nodes, detail::twoThreads());
}

namespace detail {

ObjectiveStats objectiveStats(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes,
                              bool concurrent) {
  // Two halves of the edges (on two threads for large graphs), combined in a fixed order, so the
  // sum is the same either way.
  struct Partial {
    double objective = 0.0, max_edge_cost = 0.0, sum_t2 = 0.0, sum_r2 = 0.0;
  } half[2];
  forTwoHalves(graph.numEdges(), concurrent ? 4096 : std::numeric_limits<int>::max(), [&](int begin, int end) {
    Partial& p = half[begin == 0 ? 0 : 1];
    for (int k = begin; k < end; ++k) {
      const Edge& e = graph.edges()[k];
      const Vector6d r = edgeResidual(e, T_world_nodes[e.from], T_world_nodes[e.to]);
      const double cost = 0.5 * r.dot(e.information * r);
      p.objective += cost;
      p.max_edge_cost = std::max(p.max_edge_cost, cost);
      p.sum_t2 += r.head<3>().squaredNorm();
      p.sum_r2 += r.tail<3>().squaredNorm();
    }
  });
  ObjectiveStats stats;
  stats.objective = half[0].objective + half[1].objective;
  stats.max_edge_cost = std::max(half[0].max_edge_cost, half[1].max_edge_cost);
  if (graph.numEdges() > 0) {
    stats.rms_translation = std::sqrt((half[0].sum_t2 + half[1].sum_t2) / graph.numEdges());
    stats.rms_rotation = std::sqrt((half[0].sum_r2 + half[1].sum_r2) / graph.numEdges());
  }
  return stats;
}

}  // namespace detail

double objective(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes) {
  return objectiveStats(graph, T_world_nodes).objective;
}

}  // namespace barymap
