// Back end: frames by SVD (Process 4) and projection of a free frame onto SO(3).
#include "frames.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>

namespace barymap::backend {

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
  // When det(M) > 0 the nearest rotation is M's orthogonal polar factor, found by Newton's
  // iteration X <- (g X + X^-T / g) / 2 with Higham's determinant scaling g = |det X|^(-1/3):
  // quadratic convergence, 4-6 steps for the near-rotations the solvers produce, ~10x cheaper than
  // a 3x3 SVD. X^-T = cof(X) / det X, the cofactors being cross products of X's columns (det X
  // comes with them); the scaling is dropped once det X is within 1e-3 of 1, where it no longer
  // speeds the iteration up. Otherwise (a reflection, a singular or non-finite M, no convergence)
  // the SVD with its determinant fix.
  Eigen::Matrix3d X = M;
  for (int it = 0; it < 30; ++it) {
    Eigen::Matrix3d cof;
    cof.col(0) = X.col(1).cross(X.col(2));
    cof.col(1) = X.col(2).cross(X.col(0));
    cof.col(2) = X.col(0).cross(X.col(1));
    const double det = X.col(0).dot(cof.col(0));
    if (!(det > 0.0) || !std::isfinite(det)) break;
    const double g = std::abs(det - 1.0) < 1e-3 ? 1.0 : 1.0 / std::cbrt(det);
    const Eigen::Matrix3d next = 0.5 * (g * X + cof / (det * g));
    const double change = (next - X).cwiseAbs().maxCoeff();
    X = next;
    if (change < 1e-9) return X;  // the step after this one would change it by ~1e-18
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (U * V.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return U * d.asDiagonal() * V.transpose();
}

}  // namespace barymap::backend
