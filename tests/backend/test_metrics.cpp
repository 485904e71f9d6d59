// Back end: ATE alignment and RPE against hand-computed values.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>

#include <gtest/gtest.h>

namespace barymap {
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

}  // namespace
}  // namespace barymap
