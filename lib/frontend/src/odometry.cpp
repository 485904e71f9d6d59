// Front end: scan-to-submap odometry (see odometry.hpp).
#include <barymap/frontend/odometry.hpp>

#include <barymap/backend/se3.hpp>
#include <barymap/backend/timing.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <initializer_list>

namespace barymap::frontend {

using namespace barymap::backend;

namespace {
constexpr int kErrorHistory = 20;                                // registered steps the model's error is estimated from
constexpr double kTurnStartRadians = 1.0 * M_PI / 180;           // a predicted turn beyond this gets
                                                                 // starts with less of it
constexpr double kTurnStartsDeg[] = {-20.0, -10.0, 10.0, 20.0};  // yaw changes tried on a retry
constexpr int kMaxStartsPerSide = 2;         // the starts along the travel reach this many wide stages
constexpr int kMinInlierHistory = 3;         // registered steps before the inlier ratio is judged by them
constexpr int kSpeedMemory = 5;              // registered steps whose median speed picks among aliases
constexpr double kAliasInlierMargin = 0.1;   // an alias matching within this share of the result's
                                             // inlier ratio is as good as the result
constexpr double kAliasSupportShare = 0.75;  // ...and fixing the line between the two places at
                                             // least this share as well as the result does
constexpr int kMinAccelerationHistory = 5;   // speed changes seen before a jump is judged by them
constexpr double kSpeedJumpFactor = 4.0;     // a jump: a change of speed beyond this many RMS of
                                             // the recent changes

double translationBetween(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.inverse() * b).translation().norm();
}

// The histories below keep their last `size` values.
template <class T>
void keepLast(std::deque<T>& history, const T& value, int size) {
  history.push_back(value);
  if (static_cast<int>(history.size()) > size) history.pop_front();
}

double rms(const std::deque<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v * v;
  return std::sqrt(sum / values.size());
}

double median(std::vector<double> values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The share of the scan whose matched surfaces fix direction d (RegistrationResult::support).
double supportAlong(const RegistrationResult& r, const Eigen::Vector3d& d) { return d.dot(r.support * d); }

// The median horizontal distance of the points from the sensor.
double medianRange(const Cloud& cloud) {
  if (cloud.empty()) return 0.0;
  std::vector<double> ranges;
  ranges.reserve(cloud.size());
  for (const PointT& p : cloud) ranges.push_back(std::hypot(p.x, p.y));
  return median(std::move(ranges));
}
}  // namespace

const char* toString(StepDecision decision) {
  switch (decision) {
    case StepDecision::First: return "first";
    case StepDecision::Scan: return "scan";
    case StepDecision::Retry: return "retry";
    case StepDecision::Prior: return "prior";
  }
  return "scan";
}

Odometry::Odometry(const RegistrationConfig& registration, const MotionConfig& motion, const VarianceConfig& variance,
                   int threads)
    : config_(registration), motion_(motion), variance_(variance), registration_(registration, threads) {}

void Odometry::ensureSubmap(const std::vector<Keyframe>& keyframes) {
  if (!submap_dirty_) return;
  Stopwatch watch;
  const int n = static_cast<int>(keyframes.size());
  std::vector<PlacedCloud> placed;
  std::size_t points = 0;
  for (int k = std::max(0, n - config_.submap_keyframes); k < n; ++k) {
    const RegistrationCloud cloud = keyframes[k].cloud();
    const Eigen::Matrix4d& T = keyframes[k].T_world.matrix();
    const auto same = [&](const PlacedCloud& p) { return p.source == cloud.points && p.T_world == T; };
    const auto it = std::find_if(placed_.begin(), placed_.end(), same);
    placed.push_back(it != placed_.end() ? std::move(*it)
                                         : PlacedCloud{cloud.points, T, transformedCloud(cloud, keyframes[k].T_world)});
    points += placed.back().cloud.points->size();
  }
  placed_ = std::move(placed);
  RegistrationCloud submap;
  submap.points->reserve(points);
  submap.covariances->reserve(points);
  for (const PlacedCloud& p : placed_) appendCloud(submap, p.cloud);
  registration_.setTarget(submap);
  submap_dirty_ = false;
  submap_seconds_ += watch.elapsed();
}

Odometry::Prior Odometry::predict(double dt, const Cloud& source) const {
  if (!has_velocity_) {
    // No velocity yet (a recording cut from a drive at speed starts so): anywhere the carrier can
    // reach, as far as the scan sees (its median range; two wide stages at least).
    double reach = std::min(motion_.max_speed * dt, std::max(2 * config_.max_correspondence_wide, medianRange(source)));
    if (!speeds_.empty()) {
      // The velocity was forgotten (an ambiguous step), the speed not: the carrier is no faster
      // than it was, plus what it can have gained since.
      const double since = std::max(0.0, last_time_ + dt - speeds_.back().time);
      reach = std::min(reach, (rememberedSpeed() + motion_.max_acceleration * since) * dt);
    }
    reach = std::max(config_.max_correspondence_coarse, reach);
    return {last_pose_, reach, std::min(reach, config_.max_correspondence_wide)};
  }
  const double tau = std::min(dt, motion_.prior_horizon);
  // What the carrier can do: accelerate within the horizon; beyond it, it may have stopped or
  // gone on, so the prior widens by either.
  const double speed = velocity_.head<3>().norm();
  // The velocity is the mean over the last step, so it lags by half that step: a * tau *
  // (tau + last step) / 2, not a * tau^2 / 2.
  double radius = 0.5 * motion_.max_acceleration * tau * (tau + std::min(velocity_dt_, motion_.prior_horizon));
  if (dt > tau) radius += speed * std::max(tau, dt - tau);
  radius = std::min(radius, motion_.max_speed * dt);
  // The model's recent error, 3x the RMS of its prediction errors (KISS-ICP's adaptive
  // threshold), widens the search, not what is accepted.
  double model = config_.max_correspondence_coarse;
  if (!prediction_errors_.empty()) model = 3.0 * rms(prediction_errors_);
  return {last_pose_ * expSE3(velocity_ * tau), radius, std::min(model + radius, config_.max_correspondence_wide)};
}

bool Odometry::consistent(const RegistrationResult& r, const Prior& prior, double dt) const {
  return withinGuess(r, prior) && plausible(r, dt);
}

double Odometry::gate(const Prior& prior) const { return std::max(config_.step_gate, prior.radius); }

bool Odometry::withinGuess(const RegistrationResult& r, const Prior& prior) const {
  return translationBetween(prior.guess, r.T_target_source) <= gate(prior);
}

double Odometry::minInlierRatio() const {
  if (static_cast<int>(inlier_ratios_.size()) < kMinInlierHistory) return config_.min_inlier_ratio;
  return std::max(config_.min_inlier_ratio,
                  config_.min_inlier_share * median({inlier_ratios_.begin(), inlier_ratios_.end()}));
}

bool Odometry::plausible(const RegistrationResult& r, double dt) const {
  if (!r.converged || r.inlier_ratio < minInlierRatio()) return false;
  if (dt <= 0) return true;
  const Eigen::Isometry3d step = last_pose_.inverse() * r.T_target_source;
  const double length = step.translation().norm();
  return length <= motion_.max_speed * dt &&
         logSO3(step.linear()).norm() * 180.0 / M_PI <= motion_.max_angular_rate_deg * dt;
}

double Odometry::rememberedSpeed() const {
  std::vector<double> speeds;
  for (const SpeedSample& s : speeds_) speeds.push_back(s.speed);
  return median(std::move(speeds));
}

std::vector<Eigen::Isometry3d> Odometry::alongTravel(const Prior& prior, std::initializer_list<double> shares) const {
  // Along the direction of travel, spread over the uncertainty; at rest, along the sensor's
  // horizontal axes.
  std::vector<Eigen::Vector3d> directions;
  const Eigen::Vector3d v = velocity_.head<3>();
  if (v.norm() > 1e-3) {
    directions.push_back(last_pose_.linear() * v.normalized());
  } else {
    directions.push_back(last_pose_.linear().col(0));
    directions.push_back(last_pose_.linear().col(1));
  }
  const double reach = std::min(prior.radius, kMaxStartsPerSide * config_.max_correspondence_wide);
  std::vector<Eigen::Isometry3d> starts;
  for (const Eigen::Vector3d& d : directions)
    for (double share : shares) {
      Eigen::Isometry3d start = prior.guess;
      start.translation() += share * reach * d;
      starts.push_back(start);
    }
  return starts;
}

std::vector<Eigen::Isometry3d> Odometry::otherStarts(const Prior& prior, double dt) const {
  std::vector<Eigen::Isometry3d> starts;
  if (!has_velocity_) {
    // No direction of travel: along the sensor's horizontal axes, both ways, a wide stage apart
    // out to the prior's reach (the first registration's first stage covers the nearest).
    const double spacing = config_.max_correspondence_wide;
    for (double at = spacing; at <= prior.radius + 1e-9; at += spacing)
      for (int axis : {0, 1})
        for (double sign : {-1.0, 1.0}) {
          Eigen::Isometry3d start = prior.guess;
          start.translation() += sign * at * last_pose_.linear().col(axis);
          starts.push_back(start);
        }
    return starts;
  }
  // Zero motion, where zero motion is within the prior's uncertainty (never at speed).
  if (translationBetween(prior.guess, last_pose_) <= gate(prior)) starts.push_back(last_pose_);
  // Shorter and longer steps along the direction of travel (braking, accelerating).
  for (const Eigen::Isometry3d& start : alongTravel(prior, {-1.0, -0.5, 0.5, 1.0})) starts.push_back(start);
  // A turn that began, ended or eased: the predicted step with the yaw (about the sensor's z)
  // changed; half of the change turns the translation too, as on an arc.
  const double tau = std::min(dt, motion_.prior_horizon);
  const Vector6d step = velocity_ * tau;
  std::vector<double> yaw_changes;
  for (double deg : kTurnStartsDeg) yaw_changes.push_back(deg * M_PI / 180);
  if (std::abs(step(5)) > kTurnStartRadians) yaw_changes.insert(yaw_changes.end(), {-step(5), -0.5 * step(5)});
  for (double yaw : yaw_changes) {
    const Eigen::Isometry3d half(Eigen::AngleAxisd(0.5 * yaw, Eigen::Vector3d::UnitZ()));
    starts.push_back(last_pose_ * half * expSE3(step) * half);
  }
  return starts;
}

std::vector<double> Odometry::stages(double first) const {
  if (first > config_.max_correspondence_coarse)
    return {first, config_.max_correspondence_coarse, config_.max_correspondence_fine};
  return {config_.max_correspondence_coarse, config_.max_correspondence_fine};
}

Odometry::Choice Odometry::registerScan(const RegistrationCloud& source, const Prior& prior, double dt) {
  const std::vector<double> distances = stages(prior.search);
  Choice c;
  c.result = registration_.align(source, prior.guess, distances);
  c.starts = 1;
  c.decision = StepDecision::Scan;
  c.tried.push_back(c.result);
  // A prior wider than one wide stage covers says little: every start is tried then, not only
  // when the first result is inconsistent.
  const bool wide_prior = prior.radius > config_.max_correspondence_wide;
  const bool first_consistent = consistent(c.result, prior, dt);
  if (!wide_prior && first_consistent) return c;
  const bool first_plausible = plausible(c.result, dt);
  bool found = first_consistent;
  RegistrationResult best = c.result;
  for (const Eigen::Isometry3d& start : otherStarts(prior, dt)) {
    const RegistrationResult retry = registration_.align(source, start, distances);
    ++c.starts;
    c.tried.push_back(retry);
    // Agreement waives the distance from the guess, not the overlap or the motion bounds.
    const bool agrees =
        first_plausible && plausible(retry, dt) &&
        translationBetween(c.result.T_target_source, retry.T_target_source) <= config_.retry_agreement * gate(prior);
    if (consistent(retry, prior, dt)) {
      if (!found || retry.inlier_ratio > best.inlier_ratio) best = retry, found = true;
    } else if (agrees && !found) {
      // Two starts converging to the same pose: the motion changed, the scans decide.
      best = retry.fitness < c.result.fitness ? retry : c.result;
      found = true;
    }
  }
  if (!found) {
    c.decision = StepDecision::Prior;
    return c;
  }
  if (best.T_target_source.matrix() != c.result.T_target_source.matrix()) c.decision = StepDecision::Retry;
  c.result = best;
  return c;
}

void Odometry::testRememberedSpeed(const RegistrationCloud& source, const Prior& prior, double dt, Choice& c) {
  // A change of speed beyond what the carrier can do (a car from 16 m/s to 3 m/s in a step, the
  // alias a repetitive road offers after a gap) is a hypothesis to test: a start at the remembered
  // speed in the result's direction, and resolveAmbiguity chooses between them by that speed.
  if (speeds_.empty() || dt <= 0) return;
  const Eigen::Vector3d travel = c.result.T_target_source.translation() - last_pose_.translation();
  const double speed = travel.norm() / dt;
  const double since = last_time_ + 0.5 * dt - speeds_.back().time;
  const double remembered = rememberedSpeed();
  if (since <= 0 || std::abs(speed - speeds_.back().speed) / since <= motion_.max_acceleration ||
      std::abs(speed - remembered) / since <= motion_.max_acceleration)
    return;
  const Eigen::Vector3d direction = travel.norm() > 1e-6
                                        ? Eigen::Vector3d(travel.normalized())
                                        : Eigen::Vector3d(last_pose_.linear() * velocity_.head<3>().normalized());
  Eigen::Isometry3d start = c.result.T_target_source;
  start.translation() = last_pose_.translation() + direction * remembered * dt;
  c.tried.push_back(registration_.align(source, start, stages(prior.search)));
  ++c.starts;
}

bool Odometry::resolveAmbiguity(Choice& c, const Prior& prior, double dt) const {
  // Another consistent result farther than the step gate that matches about as well: the scans
  // do not tell the two apart, the motion does, and the step is degenerate along the line between
  // them. The motion: the speed a result implies against the median of the carrier's recent
  // speeds (several steps, so that one wrong step does not decide: a car does not go from 12 to
  // 1 m/s in half a second), or the distance from the guess before there are any.
  const bool by_speed = !speeds_.empty() && dt > 0;
  const double expected_step = by_speed ? rememberedSpeed() * dt : 0.0;
  const auto misfit = [&](const RegistrationResult& x) {
    if (!by_speed) return translationBetween(prior.guess, x.T_target_source);
    return std::abs(translationBetween(last_pose_, x.T_target_source) - expected_step);
  };
  // An alias also fixes the line between the two places nearly as well.
  const auto alike = [&](const RegistrationResult& other) {
    const Eigen::Vector3d between = other.T_target_source.translation() - c.result.T_target_source.translation();
    if (between.norm() <= config_.step_gate || other.inlier_ratio < c.result.inlier_ratio - kAliasInlierMargin)
      return false;
    const Eigen::Vector3d d = between.normalized();
    return supportAlong(other, d) >= kAliasSupportShare * supportAlong(c.result, d) &&
           supportAlong(c.result, d) >= kAliasSupportShare * supportAlong(other, d);
  };
  const RegistrationResult* alias = nullptr;
  for (const RegistrationResult& other : c.tried)
    if (alike(other) && consistent(other, prior, dt) && (!alias || misfit(other) < misfit(*alias))) alias = &other;
  if (!alias) return false;
  const Eigen::Vector3d between = alias->T_target_source.translation() - c.result.T_target_source.translation();
  // With no speed known yet, the motion cannot tell them apart: the better fit is kept.
  if (by_speed && misfit(*alias) < misfit(c.result)) c.result = *alias, c.decision = StepDecision::Retry;
  c.weak_direction = between.normalized();
  return true;
}

OdometryStep Odometry::track(const RegistrationCloud& scan, double time, const std::vector<Keyframe>& keyframes) {
  OdometryStep step;
  step.fitness = variance_.min_translation_variance;
  if (!keyframes.empty()) {
    const double dt = std::max(0.0, time - last_time_);
    ensureSubmap(keyframes);
    Stopwatch watch;
    const RegistrationCloud source = subsampleCloud(scan, config_.max_source_points);
    const Prior prior = predict(dt, *source.points);
    step.prior_radius = prior.radius;
    Choice c = registerScan(source, prior, dt);
    if (c.decision != StepDecision::Prior) testRememberedSpeed(source, prior, dt, c);
    step.starts = c.starts;
    step.decision = c.decision;
    RegistrationResult& r = c.result;
    if (step.decision != StepDecision::Prior && resolveAmbiguity(c, prior, dt)) {
      step.decision = c.decision;
      step.degenerate = true;
      step.ambiguous = true;
      step.weak_direction = c.weak_direction;
    } else if (step.decision != StepDecision::Prior && r.weakest_constraint < config_.min_constraint) {
      // Degenerate (a corridor, a road without along-track structure): the prior decides the
      // weak direction, the scan the others.
      const Eigen::Vector3d d = r.weakest_direction;
      r.T_target_source.translation() += d * d.dot(prior.guess.translation() - r.T_target_source.translation());
      step.degenerate = true;
      step.weak_direction = d;
    }
    if (step.decision != StepDecision::Prior && !step.degenerate && config_.refine_source_points > 0) {
      // The start was chosen on a sparse sample; the pose is fixed by a denser one at the fine
      // distance, unless that moves it beyond the fine distance (another basin).
      const RegistrationResult fine = registration_.align(subsampleCloud(scan, config_.refine_source_points),
                                                          r.T_target_source, {config_.max_correspondence_fine});
      if (fine.converged &&
          translationBetween(r.T_target_source, fine.T_target_source) <= config_.max_correspondence_fine)
        r.T_target_source = fine.T_target_source;
    }
    if (step.decision != StepDecision::Prior) {
      step.T_world_scan = r.T_target_source;
      step.fitness = r.fitness;
      step.inlier_ratio = r.inlier_ratio;
      step.matches = r.matches;
      step.weakest_constraint = r.weakest_constraint;
      if (step.ambiguous) {
        // Two places matched alike: the step's length is a guess, and a velocity or a speed
        // learnt from it would keep the next guesses as wrong. The next scan is searched as at
        // the start.
        keepLast(inlier_ratios_, r.inlier_ratio, kErrorHistory);
        has_velocity_ = false;
      } else if (remember(r, prior, dt)) {
        step.speed_jump = step.previous_speed_jump = true;
        if (!step.degenerate) {
          step.degenerate = true;
          step.weak_direction = (r.T_target_source.translation() - last_pose_.translation()).normalized();
        }
      }
    } else {
      step.T_world_scan = prior.guess;
      step.fitness = variance_.degraded_fitness;
      step.degraded = true;
    }
    registration_seconds_ += watch.elapsed();
  }
  travelled_ += (step.T_world_scan.translation() - reported_pose_.translation()).norm();  // 0 for the first scan
  reported_pose_ = step.T_world_scan;
  if (!step.degraded) {
    last_pose_ = step.T_world_scan;
    last_time_ = time;
  }
  return step;
}

bool Odometry::remember(const RegistrationResult& r, const Prior& prior, double dt) {
  if (has_velocity_ && dt <= motion_.prior_horizon)
    keepLast(prediction_errors_, translationBetween(prior.guess, r.T_target_source), kErrorHistory);
  keepLast(inlier_ratios_, r.inlier_ratio, kErrorHistory);
  if (dt <= 0) return false;
  velocity_ = logSE3(last_pose_.inverse() * r.T_target_source) / dt;
  velocity_dt_ = dt;
  has_velocity_ = true;
  const SpeedSample sample{last_time_ + 0.5 * dt, velocity_.head<3>().norm()};
  // The change of speed against the recent changes (their RMS, measurement noise included). A
  // speed that jumps and jumps back at once is an alias the scans could not tell from the truth
  // (a walker does not step 3 m in half a second and 0.3 m in the next); a change that lasts is
  // the carrier's. Jumps stay out of the history they are judged by.
  double jump = 0.0;
  if (!speeds_.empty() && sample.time > speeds_.back().time) {
    const double change = (sample.speed - speeds_.back().speed) / (sample.time - speeds_.back().time);
    if (static_cast<int>(accelerations_.size()) >= kMinAccelerationHistory &&
        std::abs(change) > kSpeedJumpFactor * rms(accelerations_))
      jump = change;
    else
      keepLast(accelerations_, change, kErrorHistory);
  }
  const bool spike = jump * last_jump_ < 0;
  last_jump_ = spike ? 0.0 : jump;
  if (std::abs(last_jump_) > motion_.max_acceleration && sample.speed > 1e-9) {
    // A jump beyond what the carrier can do (a late time stamp, an alias) does not set the next
    // guess: its direction does, at the remembered speed, until the next step confirms or undoes it.
    velocity_.head<3>() *= rememberedSpeed() / sample.speed;
  }
  keepLast(speeds_, sample, kSpeedMemory);
  return spike;
}

}  // namespace barymap::frontend
