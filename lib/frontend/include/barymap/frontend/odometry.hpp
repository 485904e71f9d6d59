// Front end: scan-to-submap odometry. A constant-velocity motion model (a twist per second, so a
// longer gap is predicted too) gives the guess; the scan is registered against the submap of the
// last keyframes; a result farther than registration.step_gate from the guess is retried from the
// previous pose, and a scan neither start registers consistently is degraded (its guess is used).
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/registration.hpp>

#include <vector>

namespace barymap::frontend {

struct OdometryStep {
  Eigen::Isometry3d T_world_scan = Eigen::Isometry3d::Identity();
  double fitness = 0.0;   // of the registration (m^2), or variance.degraded_fitness when degraded
  bool degraded = false;  // the registration was gated or failed: the motion guess was used
};

class Odometry {
 public:
  Odometry(const RegistrationConfig& registration, const VarianceConfig& variance);

  // Tracks a scan taken at `time`. With no keyframe yet the scan defines the world frame
  // (identity); otherwise it is registered against the last registration.submap_keyframes of
  // `keyframes`.
  OdometryStep track(const RegistrationCloud& scan, double time, const std::vector<Keyframe>& keyframes);
  // Keyframes were added or moved: the submap is rebuilt before the next registration.
  void submapChanged() { submap_dirty_ = true; }
  // The back end moved the trajectory: T_new_old maps the last pose's old world to the new one.
  void correct(const Eigen::Isometry3d& T_new_old) { last_pose_ = T_new_old * last_pose_; }

  double travelled() const { return travelled_; }  // path length so far, metres
  double registrationSeconds() const { return registration_seconds_; }
  double submapSeconds() const { return submap_seconds_; }

 private:
  void ensureSubmap(const std::vector<Keyframe>& keyframes);

  RegistrationConfig config_;
  VarianceConfig variance_;
  Registration registration_;
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  Vector6d velocity_ = Vector6d::Zero();  // twist per second, [translation; rotation]
  double last_time_ = 0.0;
  double travelled_ = 0.0;
  bool has_velocity_ = false;
  bool submap_dirty_ = true;
  double registration_seconds_ = 0.0, submap_seconds_ = 0.0;
};

}  // namespace barymap::frontend
