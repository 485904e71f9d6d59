// Front end: scan registration (PCL's ICP family and NDT behind one component).
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <Eigen/Geometry>

#include <memory>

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
  double fitness = 0.0;        // mean squared distance of source points with a target point
                               // within the fine correspondence distance (m^2)
  double inlier_ratio = 0.0;   // fraction of source points with such a neighbour
};

// One registration component for odometry and loop closure, parameterised by the method
// (gicp, icp, plane, ndt). Two stages: coarse then fine maximum correspondence distance.
// The target (and its search structure, covariances or normals) is set once and reused.
class Registration {
 public:
  explicit Registration(const RegistrationConfig& config);
  ~Registration();
  Registration(const Registration&) = delete;
  Registration& operator=(const Registration&) = delete;

  void setTarget(const RegistrationCloud& target);
  // `uncertain_guess` (no motion prior yet) adds a first stage at first_stage_factor times the
  // coarse correspondence distance.
  RegistrationResult align(const RegistrationCloud& source, const Eigen::Isometry3d& guess_T_target_source,
                           bool uncertain_guess = false);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace barymap::frontend
