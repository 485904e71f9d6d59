// Front end: scan registration (PCL's ICP family and NDT behind one component).
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <Eigen/Geometry>

#include <memory>
#include <vector>

namespace barymap::frontend {

// A cloud ready for registration: its points and, for GICP, the regularised covariance of each
// point's neighbourhood (eigenvalues replaced by 1, 1, 0.001 as PCL's GICP does). Computed once per
// keyframe, then moved and merged into submaps without recomputing.
using Covariances = std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>>;
struct RegistrationCloud {
  Cloud::Ptr points{new Cloud};
  std::shared_ptr<Covariances> covariances{new Covariances};
};

// Computes the covariances from the `neighbors` nearest neighbours of each point.
RegistrationCloud prepareCloud(const Cloud::Ptr& points, int neighbors);
RegistrationCloud transformedCloud(const RegistrationCloud& cloud, const Eigen::Isometry3d& T);
RegistrationCloud subsampleCloud(const RegistrationCloud& cloud, int max_points);
void appendCloud(RegistrationCloud& into, const RegistrationCloud& more);

struct RegistrationResult {
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  bool converged = false;
  double fitness = 0.0;       // mean squared distance of source points with a target point
                              // within the fine correspondence distance (m^2)
  double inlier_ratio = 0.0;  // fraction of source points with such a neighbour
  int matches = 0;            // how many source points have one (the fitness's sample)
  // How well the translation is fixed: the share of the matches whose surface normals constrain
  // its weakest direction (smallest eigenvalue of sum n n^T over the matches, divided by their
  // number; 1/3 for a scene constraining every direction equally, 0 along a featureless corridor).
  // Known when the target has covariances (GICP); 1 otherwise.
  double weakest_constraint = 1.0;
  Eigen::Vector3d weakest_direction = Eigen::Vector3d::UnitX();  // in the target frame
  // The same sum of n n^T over the matches divided by the source's points: d' support d is the
  // share of the scan that fixes direction d, so two places a scan matches alike overall (its
  // ground) still differ by the structure that fixes the line between them. Zero without
  // covariances.
  Eigen::Matrix3d support = Eigen::Matrix3d::Zero();
};

// One registration component for odometry and loop closure, parameterised by the method
// (gicp, icp, plane, ndt). Two stages: coarse then fine maximum correspondence distance.
// The target (and its search structure, covariances or normals) is set once and reused.
class Registration {
 public:
  // With `threads` more than one, GICP's per-point work and the fitness are shared with the
  // process's helper thread; the results are the same to the bit.
  explicit Registration(const RegistrationConfig& config, int threads = 1);
  ~Registration();
  Registration(const Registration&) = delete;
  Registration& operator=(const Registration&) = delete;

  void setTarget(const RegistrationCloud& target);
  // Coarse to fine over the configured correspondence distances (coarse, fine).
  RegistrationResult align(const RegistrationCloud& source, const Eigen::Isometry3d& guess_T_target_source);
  // The same over the given maximum correspondence distances, in order (metres; the fitness and
  // inlier ratio are always measured at the fine distance).
  RegistrationResult align(const RegistrationCloud& source, const Eigen::Isometry3d& guess_T_target_source,
                           const std::vector<double>& stages);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace barymap::frontend
