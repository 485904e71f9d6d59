// Back end: trajectory error metrics against ground truth.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace barymap {

// The rigid transform T (no scale) minimising sum |T * from_k - to_k|^2 (Umeyama / Horn).
Eigen::Isometry3d alignRigid(const std::vector<Eigen::Vector3d>& from,
                             const std::vector<Eigen::Vector3d>& to);

struct AbsoluteError {
  double rmse = 0.0;  // metres
  double max = 0.0;
  int count = 0;
  Eigen::Isometry3d T_truth_estimate = Eigen::Isometry3d::Identity();  // the alignment applied
};

// ATE: RMSE of positions after SE(3) alignment of the estimate onto the truth (`align` = false
// compares them as they are).
AbsoluteError absoluteTrajectoryError(const std::vector<Eigen::Isometry3d>& estimate,
                                      const std::vector<Eigen::Isometry3d>& truth,
                                      bool align = true);

struct RelativeError {
  double translation_rmse = 0.0;  // metres
  double rotation_rmse_deg = 0.0;
  int count = 0;
};

// RPE between poses `delta` apart: the error of the relative motion, frame independent.
RelativeError relativePoseError(const std::vector<Eigen::Isometry3d>& estimate,
                                const std::vector<Eigen::Isometry3d>& truth, int delta = 1);

}  // namespace barymap
