// Back end: small SE(3)/SO(3) helpers and the objective (GTSAM convention).
#pragma once

#include <barymap/backend/old_names.hpp>

#include <barymap/backend/pose_graph.hpp>

namespace barymap::backend {

Eigen::Matrix3d skew(const Eigen::Vector3d& v);
Eigen::Matrix3d expSO3(const Eigen::Vector3d& omega);
Eigen::Vector3d logSO3(const Eigen::Matrix3d& R);
// SE(3) logarithm as [u; omega] (translation part first, g2o order).
Vector6d logSE3(const Eigen::Isometry3d& T);
Eigen::Isometry3d expSE3(const Vector6d& xi);
// Adjoint of T acting on [u; omega] twists.
Matrix6d adjoint(const Eigen::Isometry3d& T);
Eigen::Isometry3d makeIsometry(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
// Between a (s = 0) and b (s = 1): rotation by slerp, translation linear.
Eigen::Isometry3d interpolatePose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double s);

// Residual of one edge at the given poses: Log(T_i_j^-1 * T_world_i^-1 * T_world_j).
Vector6d edgeResidual(const Edge& edge, const Eigen::Isometry3d& T_world_i, const Eigen::Isometry3d& T_world_j);

struct ObjectiveStats {
  double objective = 0.0;        // 0.5 * sum r^T * info * r
  double max_edge_cost = 0.0;    // largest 0.5 r^T info r of one edge
  double rms_translation = 0.0;  // RMS of |u| over edges, metres
  double rms_rotation = 0.0;     // RMS of |omega| over edges, radians
};

ObjectiveStats objectiveStats(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes);
double objective(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes);

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using ObjectiveStats BARYMAP_OLD_NAME(ObjectiveStats) = backend::ObjectiveStats;
using backend::adjoint;
using backend::edgeResidual;
using backend::expSE3;
using backend::expSO3;
using backend::interpolatePose;
using backend::logSE3;
using backend::logSO3;
using backend::makeIsometry;
using backend::objective;
using backend::objectiveStats;
using backend::skew;
}  // namespace barymap
