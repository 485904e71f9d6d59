// Front end: scan-to-submap odometry (see odometry.hpp).
#include <barymap/frontend/odometry.hpp>

#include <barymap/backend/se3.hpp>
#include <barymap/backend/timing.hpp>

#include <algorithm>

namespace barymap::frontend {

Odometry::Odometry(const RegistrationConfig& registration, const VarianceConfig& variance)
    : config_(registration), variance_(variance), registration_(registration) {}

void Odometry::ensureSubmap(const std::vector<Keyframe>& keyframes) {
  if (!submap_dirty_) return;
  Stopwatch watch;
  RegistrationCloud submap;
  const int n = static_cast<int>(keyframes.size());
  for (int k = std::max(0, n - config_.submap_keyframes); k < n; ++k)
    appendCloud(submap, transformedCloud(keyframes[k].registration_cloud, keyframes[k].T_world));
  registration_.setTarget(submap);
  submap_dirty_ = false;
  submap_seconds_ += watch.elapsed();
}

OdometryStep Odometry::track(const RegistrationCloud& scan, double time, const std::vector<Keyframe>& keyframes) {
  OdometryStep step;
  step.fitness = variance_.min_translation_variance;
  if (!keyframes.empty()) {
    const double dt = time - last_time_;
    const Eigen::Isometry3d guess = last_pose_ * expSE3(velocity_ * (dt > 0 ? dt : 0.0));
    ensureSubmap(keyframes);
    Stopwatch watch;
    const RegistrationCloud source = subsampleCloud(scan, config_.max_source_points);
    RegistrationResult r = registration_.align(source, guess, !has_velocity_);
    const auto distance = [](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
      return (a.inverse() * b).translation().norm();
    };
    const double gate = config_.step_gate;
    if (has_velocity_ && (!r.converged || distance(guess, r.T_target_source) > gate)) {
      // The result disagrees with the motion model: retry from the previous pose. Two starts that
      // converge to the same pose are trusted (the motion changed); otherwise the scan is degraded.
      const RegistrationResult retry = registration_.align(source, last_pose_);
      if (retry.converged && distance(guess, retry.T_target_source) <= gate)
        r = retry;
      else if (retry.converged && r.converged &&
               distance(r.T_target_source, retry.T_target_source) <= config_.retry_agreement * gate)
        r = retry.fitness < r.fitness ? retry : r;
      else
        r.converged = false;
    }
    if (r.converged) {
      step.T_world_scan = r.T_target_source;
      step.fitness = r.fitness;
    } else {
      step.T_world_scan = guess;
      step.fitness = variance_.degraded_fitness;
      step.degraded = true;
    }
    if (dt > 0) {
      velocity_ = logSE3(last_pose_.inverse() * step.T_world_scan) / dt;
      has_velocity_ = true;
    }
    registration_seconds_ += watch.elapsed();
  }
  travelled_ += (step.T_world_scan.translation() - last_pose_.translation()).norm();  // 0 for the first scan
  last_pose_ = step.T_world_scan;
  last_time_ = time;
  return step;
}

}  // namespace barymap::frontend
