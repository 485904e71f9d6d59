// Back end: ATE and RPE.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>
#include "frames.hpp"

#include <cmath>
#include <stdexcept>

namespace barymap::backend {

Eigen::Isometry3d alignRigid(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  if (from.size() != to.size() || from.empty())
    throw std::invalid_argument("alignRigid: point sets must be non-empty and of equal size");
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < from.size(); ++k) mf += from[k], mt += to[k];
  mf /= static_cast<double>(from.size());
  mt /= static_cast<double>(to.size());
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < from.size(); ++k) H += (from[k] - mf) * (to[k] - mt).transpose();
  // Non-finite or overflowing coordinates make the SVD's result arbitrary: an error instead.
  if (!mf.allFinite() || !mt.allFinite() || !H.allFinite())
    throw std::invalid_argument("alignRigid: the positions are not finite or too large to align");
  // registerRotation's convention: R with R * from ~ to from H = sum from to^T.
  const Eigen::Matrix3d R = rotationFromCrossCovariance(H);
  return makeIsometry(R, mt - R * mf);
}

Similarity alignSimilarity(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  Similarity S;
  const Eigen::Isometry3d rigid = alignRigid(from, to);
  const Eigen::Matrix3d R = rigid.linear();
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < from.size(); ++k) mf += from[k], mt += to[k];
  mf /= static_cast<double>(from.size());
  mt /= static_cast<double>(to.size());
  // The rotation does not depend on the scale; the scale is then linear least squares.
  double num = 0.0, den = 0.0;
  for (size_t k = 0; k < from.size(); ++k) {
    num += (to[k] - mt).dot(R * (from[k] - mf));
    den += (from[k] - mf).squaredNorm();
  }
  if (!(den > 0.0) || !(num > 0.0) || !std::isfinite(num / den))
    throw std::invalid_argument("alignSimilarity: the positions do not spread (all at one point), no scale to fit");
  S.scale = num / den;
  S.T = makeIsometry(R, mt - S.scale * (R * mf));
  return S;
}

AbsoluteError absoluteTrajectoryError(const std::vector<Eigen::Isometry3d>& estimate,
                                      const std::vector<Eigen::Isometry3d>& truth, bool align) {
  return absoluteTrajectoryError(estimate, truth, align ? Alignment::Rigid : Alignment::None);
}

AbsoluteError absoluteTrajectoryError(const std::vector<Eigen::Isometry3d>& estimate,
                                      const std::vector<Eigen::Isometry3d>& truth, Alignment alignment) {
  if (estimate.size() != truth.size() || estimate.empty())
    throw std::invalid_argument("ATE: trajectories must be non-empty and of equal length (" +
                                std::to_string(estimate.size()) + " vs " + std::to_string(truth.size()) + ")");
  std::vector<Eigen::Vector3d> pe, pt;
  for (size_t k = 0; k < estimate.size(); ++k)
    pe.push_back(estimate[k].translation()), pt.push_back(truth[k].translation());
  AbsoluteError err;
  Similarity S;
  if (alignment == Alignment::Rigid) S.T = alignRigid(pe, pt);
  if (alignment == Alignment::Similarity) S = alignSimilarity(pe, pt);
  err.T_truth_estimate = S.T;
  err.scale = S.scale;
  double sum = 0.0;
  for (size_t k = 0; k < pe.size(); ++k) {
    const double d = (S * pe[k] - pt[k]).norm();
    sum += d * d;
    err.max = std::max(err.max, d);
  }
  err.count = static_cast<int>(pe.size());
  err.rmse = std::sqrt(sum / pe.size());
  if (!std::isfinite(err.rmse))
    throw std::invalid_argument("ATE: the errors are not finite (positions non-finite or too large)");
  return err;
}

RelativeError relativePoseError(const std::vector<Eigen::Isometry3d>& estimate,
                                const std::vector<Eigen::Isometry3d>& truth, int delta) {
  if (estimate.size() != truth.size()) throw std::invalid_argument("RPE: trajectories must be of equal length");
  RelativeError err;
  double st = 0.0, sr = 0.0;
  for (size_t k = 0; k + delta < estimate.size(); ++k) {
    const Eigen::Isometry3d de = estimate[k].inverse() * estimate[k + delta];
    const Eigen::Isometry3d dt = truth[k].inverse() * truth[k + delta];
    const Eigen::Isometry3d e = dt.inverse() * de;
    st += e.translation().squaredNorm();
    const double angle = logSO3(e.linear()).norm();
    sr += angle * angle;
    ++err.count;
  }
  if (err.count > 0) {
    err.translation_rmse = std::sqrt(st / err.count);
    err.rotation_rmse_deg = std::sqrt(sr / err.count) * 180.0 / M_PI;
  }
  if (!std::isfinite(err.translation_rmse) || !std::isfinite(err.rotation_rmse_deg))
    throw std::invalid_argument("RPE: the errors are not finite (poses non-finite or too large)");
  return err;
}

}  // namespace barymap::backend
