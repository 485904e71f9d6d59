// Back end: ATE alignment and RPE against hand-computed values.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>

#include <gtest/gtest.h>

namespace barymap::backend {
namespace {

TEST(Metrics, AteIsZeroForARigidlyMovedCopyAndExactForAKnownOffset) {
  std::vector<Eigen::Isometry3d> truth, moved, offset;
  const Eigen::Isometry3d T = makeIsometry(expSO3(Eigen::Vector3d(0.4, 0.1, -2.0)), Eigen::Vector3d(3, 4, 5));
  for (int k = 0; k < 50; ++k) {
    const Eigen::Isometry3d P = makeIsometry(expSO3(Eigen::Vector3d(0, 0, 0.1 * k)),
                                             Eigen::Vector3d(std::cos(0.2 * k), std::sin(0.3 * k), 0.05 * k));
    truth.push_back(P);
    moved.push_back(T * P);
    Eigen::Isometry3d Q = P;
    Q.translation().z() += (k % 2 ? 0.1 : -0.1);  // zero-mean offset: alignment cannot remove it
    offset.push_back(Q);
  }
  EXPECT_LT(absoluteTrajectoryError(moved, truth).rmse, 1e-12);
  EXPECT_GT(absoluteTrajectoryError(moved, truth, false).rmse, 1.0);
  EXPECT_NEAR(absoluteTrajectoryError(offset, truth, false).rmse, 0.1, 1e-12);
  EXPECT_LE(absoluteTrajectoryError(offset, truth).rmse, 0.1 + 1e-12);
  const RelativeError rpe = relativePoseError(moved, truth);
  EXPECT_LT(rpe.translation_rmse, 1e-12);
  EXPECT_LT(rpe.rotation_rmse_deg, 1e-9);
  EXPECT_EQ(rpe.count, 49);
}

// Sim(3): a copy scaled by 0.37 and moved aligns to zero error with the scale recovered, where
// SE(3) cannot; with noise the scale is still the least-squares one (checked against a 1-D scan).
TEST(Metrics, SimilarityAlignmentRecoversScale) {
  std::vector<Eigen::Isometry3d> truth, scaled;
  const Eigen::Isometry3d T = makeIsometry(expSO3(Eigen::Vector3d(-0.3, 0.2, 1.1)), Eigen::Vector3d(-7, 2, 1));
  const double s = 0.37;
  for (int k = 0; k < 60; ++k) {
    const Eigen::Isometry3d P = makeIsometry(expSO3(Eigen::Vector3d(0, 0, 0.1 * k)),
                                             Eigen::Vector3d(10 * std::cos(0.1 * k), 6 * std::sin(0.1 * k), 0.2 * k));
    truth.push_back(P);
    Eigen::Isometry3d Q = P;
    Q.translation() *= s;
    scaled.push_back(T * Q);
  }
  const AbsoluteError sim = absoluteTrajectoryError(scaled, truth, Alignment::Similarity);
  EXPECT_LT(sim.rmse, 1e-9);
  EXPECT_NEAR(sim.scale, 1.0 / s, 1e-9);
  EXPECT_GT(absoluteTrajectoryError(scaled, truth, Alignment::Rigid).rmse, 1.0);
  // With a zero-mean bump the best scale is a minimum of the RMSE over s: no other scale does better.
  for (size_t k = 0; k < scaled.size(); ++k) scaled[k].translation().z() += (k % 3 ? 0.05 : -0.1);
  const AbsoluteError noisy = absoluteTrajectoryError(scaled, truth, Alignment::Similarity);
  for (double f : {0.99, 0.999, 1.001, 1.01}) {
    std::vector<Eigen::Vector3d> from, to;
    for (size_t k = 0; k < scaled.size(); ++k)
      from.push_back(scaled[k].translation()), to.push_back(truth[k].translation());
    Similarity other = alignSimilarity(from, to);
    other.scale *= f;
    // Re-fit the translation for the changed scale (the centroids must still coincide).
    Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < from.size(); ++k) mf += from[k], mt += to[k];
    mf /= from.size(), mt /= to.size();
    other.T.translation() = mt - other.scale * (other.T.linear() * mf);
    double sum = 0.0;
    for (size_t k = 0; k < from.size(); ++k) sum += (other * from[k] - to[k]).squaredNorm();
    EXPECT_GT(std::sqrt(sum / from.size()), noisy.rmse) << "scale factor " << f;
  }
  // No spread, no scale: an error, not a division by zero.
  const std::vector<Eigen::Isometry3d> still(5, Eigen::Isometry3d::Identity());
  EXPECT_THROW(absoluteTrajectoryError(still, still, Alignment::Similarity), std::invalid_argument);
}

}  // namespace
}  // namespace barymap::backend
