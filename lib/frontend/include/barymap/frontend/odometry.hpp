// Front end: scan-to-submap odometry. A constant-velocity prior (a twist per second, extrapolated
// over at most motion.prior_horizon) gives the guess and its uncertainty: the model's recent error
// plus what the carrier's acceleration can do in the gap. Registration runs coarse to fine from a
// first correspondence distance that covers that uncertainty. A result is trusted when it is
// consistent with the motion (within the uncertainty of the guess, below the speed and turn rate
// limits, at a speed reachable from the recent speeds) and matches about as well as the recent
// scans did; otherwise the other plausible starts are tried (zero motion only where zero motion is
// within the uncertainty), and a scan no start registers consistently is degraded: its guess is
// used with a weak edge, and the next scan is predicted from the last registered one, its
// uncertainty grown by the whole gap since. With no velocity (the first step, or after a step
// two places matched alike, which teaches none) the search reaches as far as the carrier can
// have gone and the scan sees.
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/registration.hpp>

#include <deque>
#include <initializer_list>
#include <vector>

namespace barymap::frontend {

// Who decided a scan's pose.
enum class StepDecision {
  First,  // the first scan defines the world frame
  Scan,   // registration from the motion guess
  Retry,  // registration from another start, consistent with the motion bounds
  Prior,  // degraded: no start registered consistently, the motion guess was used
};
const char* toString(StepDecision decision);

struct OdometryStep {
  Eigen::Isometry3d T_world_scan = Eigen::Isometry3d::Identity();
  double fitness = 0.0;             // of the registration (m^2), or variance.degraded_fitness when degraded
  double inlier_ratio = 0.0;        // of the registration used (0 when degraded)
  int matches = 0;                  // of the registration used (0 when degraded)
  double prior_radius = 0.0;        // metres: the motion guess's uncertainty (0 for the first scan)
  double weakest_constraint = 1.0;  // of the registration used (RegistrationResult)
  int starts = 0;                   // registrations tried
  StepDecision decision = StepDecision::First;
  bool degraded = false;  // decision == Prior
  // The registration was degenerate (weakest_constraint below registration.min_constraint): its
  // translation along weak_direction (world frame) is the motion prior's.
  bool degenerate = false;
  // Degenerate because starts converged to places farther apart than registration.step_gate that
  // match as well and fix the line between them as well (an alias along a repetitive road): the
  // one nearer the speed last known is used, or with none known the better fit.
  bool ambiguous = false;
  // Degenerate because its speed and the previous registered step's jumped far beyond the recent
  // changes, one up and one down (a walker at 0.5 m/s does not step 3 m in half a second and
  // 0.3 m in the next): the scans matched, the motion does not confirm it. With
  // previous_speed_jump the step before is one of the two (the mapper marks its record).
  bool speed_jump = false;
  bool previous_speed_jump = false;
  Eigen::Vector3d weak_direction = Eigen::Vector3d::UnitX();
};

class Odometry {
 public:
  // `threads`: those of its registration (Registration; the result is the same).
  Odometry(const RegistrationConfig& registration, const MotionConfig& motion, const VarianceConfig& variance,
           int threads = 1);

  // Tracks a scan taken at `time`. With no keyframe yet the scan defines the world frame
  // (identity); otherwise it is registered against the last registration.submap_keyframes of
  // `keyframes`.
  OdometryStep track(const RegistrationCloud& scan, double time, const std::vector<Keyframe>& keyframes);
  // Keyframes were added or moved: the submap is rebuilt before the next registration.
  void submapChanged() { submap_dirty_ = true; }
  // The back end moved the trajectory: T_new_old maps the last pose's old world to the new one.
  void correct(const Eigen::Isometry3d& T_new_old) {
    last_pose_ = T_new_old * last_pose_;
    reported_pose_ = T_new_old * reported_pose_;
  }

  double travelled() const { return travelled_; }  // path length so far, metres
  // The inlier ratio below which a result is not trusted as it is: registration.min_inlier_share
  // of the recent registrations' median, at least registration.min_inlier_ratio.
  double minInlierRatio() const;
  // The latest velocity, a twist per second in the sensor frame (zero before the second scan).
  backend::Vector6d velocity() const { return has_velocity_ ? velocity_ : backend::Vector6d::Zero(); }
  double registrationSeconds() const { return registration_seconds_; }
  double submapSeconds() const { return submap_seconds_; }

 private:
  struct Prior {
    Eigen::Isometry3d guess;
    double radius;  // metres: how far the truth may be from the guess, by the motion bounds
    double search;  // metres: the first correspondence distance: the model's recent error
                    // added, at most registration.max_correspondence_wide
  };
  Prior predict(double dt, const Cloud& source) const;  // the source's reach matters with no velocity
  // Consistent = within the guess's uncertainty and plausible: enough overlap
  // (registration.min_inlier_ratio) and within the speed and turn-rate bounds.
  bool consistent(const RegistrationResult& r, const Prior& prior, double dt) const;
  bool withinGuess(const RegistrationResult& r, const Prior& prior) const;
  double gate(const Prior& prior) const;  // the distance from the guess within which a result is taken
  bool plausible(const RegistrationResult& r, double dt) const;
  double rememberedSpeed() const;  // the median speed of the last registered steps (m/s; some needed)
  // What registration made of a scan: the result chosen, by whom, and every start's result.
  struct Choice {
    RegistrationResult result;
    StepDecision decision = StepDecision::Scan;
    int starts = 0;
    std::vector<RegistrationResult> tried;
    Eigen::Vector3d weak_direction = Eigen::Vector3d::UnitX();  // set by resolveAmbiguity
  };
  Choice registerScan(const RegistrationCloud& source, const Prior& prior, double dt);
  // A result whose change of speed is beyond motion.max_acceleration: one more start, at the
  // remembered speed, for resolveAmbiguity to weigh.
  void testRememberedSpeed(const RegistrationCloud& source, const Prior& prior, double dt, Choice& choice);
  // Another start's consistent result, farther than the step gate, matching as well: the one
  // nearer the remembered speed is kept (with none, the one chosen) and the step marked
  // ambiguous (returns true).
  bool resolveAmbiguity(Choice& choice, const Prior& prior, double dt) const;
  // A registered step: the model's error, the inlier ratio, the velocity and speed it learns.
  // Returns whether it and the step before jumped in speed, up and down (OdometryStep::speed_jump).
  bool remember(const RegistrationResult& r, const Prior& prior, double dt);
  // The prior's guess moved along the direction of travel by these shares of its uncertainty.
  std::vector<Eigen::Isometry3d> alongTravel(const Prior& prior, std::initializer_list<double> shares) const;
  // The starts tried when the guess's result is not consistent (or the prior is wide).
  std::vector<Eigen::Isometry3d> otherStarts(const Prior& prior, double dt) const;
  std::vector<double> stages(double first) const;  // correspondence distances
  void ensureSubmap(const std::vector<Keyframe>& keyframes);

  RegistrationConfig config_;
  MotionConfig motion_;
  VarianceConfig variance_;
  Registration registration_;
  // The submap's keyframe clouds moved into the world, reused while a keyframe keeps its pose.
  struct PlacedCloud {
    Cloud::ConstPtr source;  // the keyframe's cloud it was moved from (held: no other can take its address)
    Eigen::Matrix4d T_world;
    RegistrationCloud cloud;
  };
  std::vector<PlacedCloud> placed_;
  // The last registered scan: predictions start from it, over the whole gap since (degraded
  // scans between do not move it).
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  double last_time_ = 0.0;
  Eigen::Isometry3d reported_pose_ = Eigen::Isometry3d::Identity();  // the last scan's, degraded or not
  backend::Vector6d velocity_ = backend::Vector6d::Zero();           // twist per second, [translation; rotation]
  double velocity_dt_ = 0.0;                                         // seconds the velocity was measured over
  std::deque<double> prediction_errors_;                             // metres, of the last registered steps
  std::deque<double> inlier_ratios_;                                 // of the last registered steps
  struct SpeedSample {
    double time;   // the middle of the step, seconds
    double speed;  // its mean speed, m/s
  };
  std::deque<SpeedSample> speeds_;    // of the last registered steps
  std::deque<double> accelerations_;  // m/s^2: the changes of speed between them, jumps left out
  double last_jump_ = 0.0;            // m/s^2: the last step's jump in speed (0: none)
  double travelled_ = 0.0;
  bool has_velocity_ = false;
  bool submap_dirty_ = true;
  double registration_seconds_ = 0.0, submap_seconds_ = 0.0;
};

}  // namespace barymap::frontend
