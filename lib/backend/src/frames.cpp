// Back end: frames by SVD (Process 4) and projection of a free frame onto SO(3).
#include <barymap/backend/frames.hpp>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>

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
  // When det(M) > 0 the nearest rotation is M's orthogonal polar factor, found by Newton's
  // iteration X <- (g X + X^-T / g) / 2 with Higham's determinant scaling g = |det X|^(-1/3):
  // quadratic convergence, 4-6 steps for the near-rotations the solvers produce, ~10x cheaper than
  // a 3x3 SVD. Otherwise (a reflection, a singular or non-finite M, no convergence) the SVD with
  // its determinant fix.
  const double det_m = M.determinant();
  if (det_m > 0.0 && std::isfinite(det_m)) {
    Eigen::Matrix3d X = M;
    double det = det_m;
    for (int it = 0; it < 30 && det > 0.0 && std::isfinite(det); ++it) {
      const double g = 1.0 / std::cbrt(det);
      const Eigen::Matrix3d next = 0.5 * (g * X + X.inverse().transpose() / g);
      const double change = (next - X).cwiseAbs().maxCoeff();
      X = next;
      if (change < 1e-9) return X;  // the step after this one would change it by ~1e-18
      det = X.determinant();
    }
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (U * V.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return U * d.asDiagonal() * V.transpose();
}

}  // namespace barymap
