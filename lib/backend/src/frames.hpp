// Back end (internal): rotations from point sets and free frames: the paper's frames by SVD
// (section 7, Process 4), the linear mode's projections, the rigid alignment of metrics.
#pragma once

#include <Eigen/Core>

namespace barymap::backend {

// The rotation R minimising sum_k w_k |R * p_k - q_k|^2 (point-set registration by SVD):
// H = sum w_k p_k q_k^T = U S V^T, R = V diag(1, 1, det(V U^T)) U^T. With p the relative
// positions of a node's neighbours and virtual nodes in the world frame and q the same in the
// node's frame, R maps world to node, so the node's world rotation is R^T.
Eigen::Matrix3d registerRotation(const Eigen::Matrix3Xd& p_world, const Eigen::Matrix3Xd& q_local,
                                 const Eigen::VectorXd& weights);

// The same from the (weighted) cross-covariance H = sum w_k p_k q_k^T.
Eigen::Matrix3d rotationFromCrossCovariance(const Eigen::Matrix3d& H);

// The rotation nearest to M in the Frobenius norm (a free frame projected onto SO(3)).
Eigen::Matrix3d projectToRotation(const Eigen::Matrix3d& M);

}  // namespace barymap::backend
