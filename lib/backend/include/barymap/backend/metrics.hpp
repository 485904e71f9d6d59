// Back end: trajectory error metrics against ground truth.
#pragma once

#include <barymap/backend/old_names.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace barymap::backend {

// The rigid transform T (no scale) minimising sum |T * from_k - to_k|^2 (Umeyama / Horn).
Eigen::Isometry3d alignRigid(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to);

// The similarity (scale s, rotation R, translation t) minimising sum |s R from_k + t - to_k|^2
// (Umeyama 1991): for estimates whose scale is unknown or drifts (monocular, scale-free odometry).
struct Similarity {
  double scale = 1.0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  // R and t
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return T.linear() * (scale * p) + T.translation(); }
};
Similarity alignSimilarity(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to);

enum class Alignment { None, Rigid, Similarity };

struct AbsoluteError {
  double rmse = 0.0;  // metres
  double max = 0.0;
  int count = 0;
  Eigen::Isometry3d T_truth_estimate = Eigen::Isometry3d::Identity();  // the alignment applied
  double scale = 1.0;                                                  // its scale (Similarity)
};

// ATE: RMSE of positions after aligning the estimate onto the truth: SE(3) (the default), Sim(3),
// or none (compares them as they are; `align` = false).
AbsoluteError absoluteTrajectoryError(const std::vector<Eigen::Isometry3d>& estimate,
                                      const std::vector<Eigen::Isometry3d>& truth, Alignment alignment);
AbsoluteError absoluteTrajectoryError(const std::vector<Eigen::Isometry3d>& estimate,
                                      const std::vector<Eigen::Isometry3d>& truth, bool align = true);

struct RelativeError {
  double translation_rmse = 0.0;  // metres
  double rotation_rmse_deg = 0.0;
  int count = 0;
};

// RPE between poses `delta` apart: the error of the relative motion, frame independent.
RelativeError relativePoseError(const std::vector<Eigen::Isometry3d>& estimate,
                                const std::vector<Eigen::Isometry3d>& truth, int delta = 1);

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using AbsoluteError BARYMAP_OLD_NAME(AbsoluteError) = backend::AbsoluteError;
using Alignment BARYMAP_OLD_NAME(Alignment) = backend::Alignment;
using RelativeError BARYMAP_OLD_NAME(RelativeError) = backend::RelativeError;
using Similarity BARYMAP_OLD_NAME(Similarity) = backend::Similarity;
using backend::absoluteTrajectoryError;
using backend::alignRigid;
using backend::alignSimilarity;
using backend::relativePoseError;
}  // namespace barymap
