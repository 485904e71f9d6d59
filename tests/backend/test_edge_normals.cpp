// Back end tests: the rotation rows' weight matrix and the normal blocks built from it, against
// the eigen-decomposition definition and against the edge's rotation information itself.
#include "edge_normals.hpp"

#include <barymap/backend/se3.hpp>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <random>

namespace barymap::backend::detail {
namespace {

Eigen::Matrix3d randomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

// The definition: virtual nodes along the eigenvectors of Omega_R, weights (sum lambda) / 2 -
// lambda_k floored at 1e-6 lambda_max, negative eigenvalues taken as 0. Eigen's iterative solver
// here, not the direct one the code's fallback uses.
Eigen::Matrix3d weightByDefinition(const Eigen::Matrix3d& omega) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (omega + omega.transpose()));
  const Eigen::Vector3d lambda = eig.eigenvalues().cwiseMax(0.0);
  Eigen::Matrix3d W = Eigen::Matrix3d::Zero();
  for (int k = 0; k < 3; ++k) {
    const double w = std::max(0.5 * lambda.sum() - lambda[k], 1e-6 * lambda.maxCoeff());
    W += w * eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose();
  }
  return W;
}

Matrix6d informationWithRotationPart(const Eigen::Matrix3d& omega) {
  Matrix6d information = Matrix6d::Identity();
  information.bottomRightCorner<3, 3>() = omega;
  return information;
}

TEST(RotationRows, WeightMatrixMatchesTheEigenDefinition) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Eigenvalue triples: isotropic, mildly and strongly anisotropic (one eigenvalue above the sum
  // of the others: its weight is floored), singular, and one slightly negative.
  const std::vector<Eigen::Vector3d> spectra = {{400, 400, 400}, {400, 400, 99}, {1, 2, 3},      {1e4, 1, 1},
                                                {2e9, 1, 2},     {5, 5, 0},      {10, 3, -1e-9}, {1e-6, 2e-6, 1.5e-6}};
  for (const Eigen::Vector3d& lambda : spectra) {
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Matrix3d V = randomRotation(rng);
      const Eigen::Matrix3d omega = V * lambda.asDiagonal() * V.transpose();
      const Eigen::Matrix3d expected = weightByDefinition(omega);
      const Eigen::Matrix3d W = rotationRows(informationWithRotationPart(omega)).W;
      EXPECT_LE((W - expected).norm(), 1e-9 * expected.norm()) << "eigenvalues " << lambda.transpose() << "\nW\n"
                                                               << W << "\nexpected\n"
                                                               << expected;
    }
  }
}

TEST(RotationRows, NormalBlockReproducesTheRotationInformationToFirstOrder) {
  // For frames M_i = R_i, M_j = R_i R_ij Exp(eps theta): the rows' cost, summed over the three
  // coordinate rows, is eps^2 theta^T Omega_R theta + O(eps^3) (docs/design.md, the linear mode, stage 1).
  std::mt19937 rng(11);
  std::normal_distribution<double> n;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix3d V = randomRotation(rng);
    const Eigen::Vector3d lambda(1.0 + 9.0 * std::abs(n(rng)), 1.0 + 9.0 * std::abs(n(rng)),
                                 1.0 + 9.0 * std::abs(n(rng)));
    const Eigen::Matrix3d omega = V * lambda.asDiagonal() * V.transpose();
    if (2.0 * lambda.maxCoeff() >= lambda.sum()) continue;  // a floored weight: not exact
    const RotationRows rows = rotationRows(informationWithRotationPart(omega));
    const Eigen::Matrix3d R_ij = randomRotation(rng), R_i = randomRotation(rng);
    const Eigen::Vector3d theta(n(rng), n(rng), n(rng));
    const Eigen::Matrix<double, 6, 6> G = rotationEdgeNormal(R_ij, rows);
    for (double eps : {1e-3, 1e-4}) {
      const Eigen::Matrix3d M_j = R_i * R_ij * expSO3(eps * theta);
      double cost = 0.0;
      for (int r = 0; r < 3; ++r) {  // one coordinate row of both frames
        Eigen::Matrix<double, 6, 1> x;
        x << R_i.row(r).transpose(), M_j.row(r).transpose();
        cost += x.dot(G * x);
      }
      const double expected = eps * eps * theta.dot(omega * theta);
      EXPECT_NEAR(cost, expected, 20.0 * eps * expected) << "eps " << eps;
    }
  }
}

TEST(RotationRows, JointNormalHoldsTheRotationBlockAndTheTranslationRow) {
  std::mt19937 rng(3);
  Edge edge;
  edge.from = 0, edge.to = 1;
  edge.T_from_to.linear() = randomRotation(rng);
  edge.T_from_to.translation() = Eigen::Vector3d(1.0, -2.0, 0.5);
  const Eigen::Matrix3d V = randomRotation(rng);
  edge.information = informationWithRotationPart(V * Eigen::Vector3d(3, 4, 5).asDiagonal() * V.transpose());
  edge.information.topLeftCorner<3, 3>() *= 7.0;
  const RotationRows rows = rotationRows(edge.information);
  const Eigen::Matrix<double, 8, 8> G = jointEdgeNormal(edge, rows);
  const Eigen::Matrix<double, 6, 6> Gr = rotationEdgeNormal(edge.T_from_to.linear(), rows);
  // x = [p_i, m_i, p_j, m_j] for one coordinate row: the cost is tau (p_j - p_i - m_i . t)^2
  // plus the rotation rows' cost of (m_i, m_j).
  std::normal_distribution<double> n;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::Matrix<double, 8, 1> x;
    for (int k = 0; k < 8; ++k) x[k] = n(rng);
    Eigen::Matrix<double, 6, 1> m;
    m << x.segment<3>(1), x.segment<3>(5);
    const double residual = x[4] - x[0] - x.segment<3>(1).dot(edge.T_from_to.translation());
    const double expected = 7.0 * residual * residual + m.dot(Gr * m);
    EXPECT_NEAR(x.dot(G * x), expected, 1e-10 * std::abs(expected));
  }
}

}  // namespace
}  // namespace barymap::backend::detail
