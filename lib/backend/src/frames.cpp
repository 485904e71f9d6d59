// Back end: frames by SVD (Process 4) and projection of a free frame onto SO(3).
#include <barymap/backend/frames.hpp>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace barymap {

Eigen::Matrix3d registerRotation(const Eigen::Matrix3Xd& p_world, const Eigen::Matrix3Xd& q_local,
                                 const Eigen::VectorXd& weights) {
  return rotationFromCrossCovariance(p_world * weights.asDiagonal() * q_local.transpose());
}

Eigen::Matrix3d rotationFromCrossCovariance(const Eigen::Matrix3d& H) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (V * U.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return V * d.asDiagonal() * U.transpose();
}

Eigen::Matrix3d projectToRotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (U * V.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return U * d.asDiagonal() * V.transpose();
}

}  // namespace barymap
