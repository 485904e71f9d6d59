// Front end: loop closure by proximity, verified by registration (see loop_closure.hpp).
#include <barymap/frontend/loop_closure.hpp>

#include <barymap/backend/timing.hpp>
#include <barymap/frontend/registration.hpp>

#include "parallel.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace barymap::frontend {

using namespace barymap::backend;

namespace {
// Metres of travel a loop's correction of the estimate is used for: about where the drift since
// (loop_closure.radius_per_travel of the travel) would reach the fixed search radius.
constexpr double kCorrectionReach = 250.0;
}  // namespace

LoopCloser::LoopCloser(const LoopClosureConfig& loops, const RegistrationConfig& registration,
                       const VarianceConfig& variance, int threads)
    : config_(loops),
      registration_(registration),
      variance_(variance),
      threads_(threads),
      index_(loops.search_radius) {}

void LoopCloser::addKeyframe(int k, const Keyframe& keyframe) {
  if (!index_stale_) index_.insert(k, keyframe.T_world.translation(), keyframe.travelled, keyframe.drive);
  drive_first_.emplace(keyframe.drive, k);
}

void LoopCloser::refreshIndex(const std::vector<Keyframe>& keyframes) {
  if (!index_stale_) return;
  index_.clear();
  for (size_t k = 0; k < keyframes.size(); ++k)
    index_.insert(static_cast<int>(k), keyframes[k].T_world.translation(), keyframes[k].travelled, keyframes[k].drive);
  index_stale_ = false;
}

void LoopCloser::adoptLoops(const std::vector<KeyframeEdge>& loops, const std::set<std::pair<int, int>>& tried) {
  loops_.insert(loops_.end(), loops.begin(), loops.end());
  tried_.insert(tried.begin(), tried.end());
}

LoopCloser::Plan LoopCloser::plan(int q, const std::vector<Keyframe>& keyframes, bool online) const {
  Plan p;
  p.q = q;
  if (q % config_.every_keyframes != 0) return p;
  const Keyframe& query = keyframes[q];
  // The last accepted loop says where its query keyframe is; until the graph agrees (its solve may
  // have left the loop out, uncorroborated), later queries are searched and registered from their
  // estimate moved by the same correction, so the revisit's next loops can corroborate it.
  p.estimate = query.T_world;
  if (online && last_loop_ && keyframes[last_loop_->q].drive == query.drive &&
      query.travelled - last_loop_->travelled <= kCorrectionReach)
    p.estimate = keyframes[last_loop_->k].T_world * last_loop_->T_k_q * keyframes[last_loop_->q].T_world.inverse() *
                 query.T_world;
  // Once optimised, a candidate farther than a loop may be long cannot pass: it is not tried.
  const auto since = last_loop_travelled_.find(query.drive);
  const double drift = config_.radius_per_travel *
                       std::max(0.0, query.travelled - (since == last_loop_travelled_.end() ? 0.0 : since->second));
  const double radius = online ? config_.search_radius + drift
                               : std::min(config_.search_radius, config_.max_offset + config_.recheck_margin);
  // A candidate less than twice the radius behind along the path is the road just driven, not a
  // revisit.
  const double gap = std::max(config_.min_travel_gap, 2 * radius);
  p.candidates = index_.query(
      p.estimate.translation(), query.travelled, radius, gap, config_.max_candidates,
      [&](int k) {
        return k >= q || tried_.count({k, q}) > 0 || (query.chunk >= 0 && keyframes[k].chunk == query.chunk);
      },
      query.drive);
  return p;
}

bool LoopCloser::commit(const Plan& plan, const std::vector<LoopVerdict>& verdicts, bool online, const Keyframe& query,
                        std::vector<LoopAttempt>& attempts) {
  bool accepted_any = false;
  for (size_t c = 0; c < plan.candidates.size(); ++c) {
    const LoopVerdict& v = verdicts[c];
    tried_.insert({plan.candidates[c].second, plan.q});
    attempts.push_back(v.attempt);
    if (!v.attempt.accepted) continue;
    loops_.push_back(v.edge);
    accepted_any = true;
    if (online) last_loop_ = LastLoop{v.edge.kf_a, plan.q, v.edge.T_a_b, query.travelled};
  }
  if (accepted_any) {
    double& since = last_loop_travelled_[query.drive];
    since = std::max(since, query.travelled);
  }
  return accepted_any;
}

bool LoopCloser::search(int q, const std::vector<Keyframe>& keyframes, bool online,
                        std::vector<LoopAttempt>& attempts) {
  const size_t before = loops_.size();
  runSearches({q}, keyframes, online, true, 1, attempts);  // beside the tracking: one worker
  return loops_.size() > before;
}

size_t LoopCloser::searchInOrder(const std::vector<int>& queries, const std::vector<Keyframe>& keyframes, bool online,
                                 bool stop_at_loop, std::vector<LoopAttempt>& attempts) {
  return runSearches(queries, keyframes, online, stop_at_loop, threads_, attempts);
}

size_t LoopCloser::runSearches(const std::vector<int>& queries, const std::vector<Keyframe>& keyframes, bool online,
                               bool stop_at_loop, int workers, std::vector<LoopAttempt>& attempts) {
  Stopwatch watch;
  refreshIndex(keyframes);
  std::vector<Plan> plans;
  std::vector<std::pair<size_t, size_t>> jobs;  // (plan, candidate)
  for (int q : queries) {
    plans.push_back(plan(q, keyframes, online));
    for (size_t c = 0; c < plans.back().candidates.size(); ++c) jobs.emplace_back(plans.size() - 1, c);
  }
  // Each job with the bounds of the state it was planned in.
  std::vector<LoopVerification> handed;
  for (const auto& [plan_index, c] : jobs) {
    const Plan& p = plans[plan_index];
    const int last = online ? p.q : static_cast<int>(keyframes.size()) - 1;
    handed.push_back({p.candidates[c].second, p.q, p.estimate, p.candidates[c].first, maxOffset(keyframes, last)});
  }
  std::vector<LoopVerdict> got(jobs.size());
  if (verifier_ && !jobs.empty()) {
    got = verifier_(handed, keyframes);  // elsewhere
    if (got.size() != jobs.size())
      throw std::runtime_error("the verifier gave " + std::to_string(got.size()) + " verdicts for " +
                               std::to_string(jobs.size()) + " loop candidates");
  } else {
    got = verifyLoops(handed, keyframes, config_, registration_, variance_, workers, threads_);
  }
  const int round = rounds_++;
  std::vector<std::vector<LoopVerdict>> verdicts(plans.size());
  for (size_t i = 0; i < plans.size(); ++i) verdicts[i].resize(plans[i].candidates.size());
  for (size_t j = 0; j < jobs.size(); ++j) {
    verdicts[jobs[j].first][jobs[j].second] = std::move(got[j]);
    verdicts[jobs[j].first][jobs[j].second].attempt.round = round;
  }
  size_t done = 0;
  for (; done < plans.size(); ++done) {
    const bool accepted = commit(plans[done], verdicts[done], online, keyframes[plans[done].q], attempts);
    if (accepted && stop_at_loop) {
      ++done;
      break;
    }
  }
  seconds_ += watch.elapsed();
  return done;
}

namespace {
std::string fewMatched(double min_ratio) {
  char text[64];
  std::snprintf(text, sizeof text, "fewer than %g%% of points matched", 100.0 * min_ratio);
  return text;
}
}  // namespace

double LoopCloser::maxOffset(const std::vector<Keyframe>& keyframes, int last) const {
  // On a revisit the nearest keyframe may be half a keyframe spacing away: with keyframes metres
  // apart (a vehicle), the bound grows to 0.6 of the mean spacing (of the keyframes up to `last`).
  const int first = drive_first_.count(keyframes[last].drive) ? drive_first_.at(keyframes[last].drive) : 0;
  const double spacing = last > first ? keyframes[last].travelled / (last - first) : 0.0;
  return std::max(config_.max_offset, 0.6 * spacing);
}

std::pair<int, int> targetWindow(const LoopVerification& job, int half_window) {
  return {std::max(0, job.k - half_window), std::min(job.q - 1, job.k + half_window)};
}

namespace {
LoopVerdict verified(const LoopVerification& job, const std::vector<Keyframe>& keyframes,
                     const LoopClosureConfig& loops, const RegistrationConfig& registration,
                     const VarianceConfig& variance, int threads) {
  const int k = job.k, q = job.q;
  const Eigen::Isometry3d& estimate = job.estimate;
  const double distance = job.distance;
  const Keyframe& query = keyframes[q];
  LoopVerdict verdict;
  LoopAttempt& attempt = verdict.attempt;
  attempt.query_scan = query.scan;
  attempt.candidate_scan = keyframes[k].scan;
  attempt.distance = distance;
  // The target: the candidate and its neighbours on its drive, but none within the travel gap of
  // the query.
  RegistrationCloud target;
  const auto [first, last] = targetWindow(job, loops.submap_half_window);
  for (int m = first; m <= last; ++m)
    if (keyframes[m].drive == keyframes[k].drive &&
        (keyframes[m].drive != query.drive || query.travelled - keyframes[m].travelled >= loops.min_travel_gap))
      appendCloud(target, transformedCloud(keyframes[m].cloud(), keyframes[m].T_world));
  if (static_cast<int>(target.points->size()) < loops.min_target_points) {
    attempt.reason = "target submap too small";
    return verdict;
  }
  Registration aligner(registration, threads);
  aligner.setTarget(target);
  // From the query's estimate. Beyond the fixed radius (drift) the wide stage comes first, and a
  // second start at the candidate's own pose must land on the same pose: along a road with
  // periodic structure (posts, poles) one start alone registered places 10 m apart as one.
  std::vector<double> stages = {registration.max_correspondence_coarse, registration.max_correspondence_fine};
  const bool far = distance > loops.search_radius;
  if (far) stages.insert(stages.begin(), registration.max_correspondence_wide);
  const RegistrationCloud source = subsampleCloud(query.cloud(), loops.max_source_points);
  const RegistrationResult r = aligner.align(source, estimate, stages);
  const Eigen::Isometry3d T_k_q = keyframes[k].T_world.inverse() * r.T_target_source;
  attempt.fitness = r.fitness;
  attempt.inlier_ratio = r.inlier_ratio;
  attempt.offset = T_k_q.translation().norm();
  if (!r.converged)
    attempt.reason = "registration did not converge";
  else if (r.fitness > loops.max_fitness)
    attempt.reason = "fitness above loop_closure.max_fitness";
  else if (r.inlier_ratio < loops.min_inlier_ratio)
    attempt.reason = fewMatched(loops.min_inlier_ratio);
  else if (attempt.offset > job.max_offset)
    attempt.reason = "offset above loop_closure.max_offset";
  if (!attempt.reason.empty()) return verdict;
  // Only a loop that passed is registered from the second start.
  bool agree = true;
  if (far) {
    Eigen::Isometry3d same_place = keyframes[k].T_world;
    same_place.linear() = estimate.linear();
    const RegistrationResult second = aligner.align(source, same_place, stages);
    agree = (r.T_target_source.inverse() * second.T_target_source).translation().norm() <=
            registration.retry_agreement * registration.step_gate;
  }
  if (!agree)
    attempt.reason = "a second start (the candidate's pose) registered elsewhere";
  else {
    attempt.accepted = true;
    verdict.edge = {k, q, T_k_q, edgeInformation(variance, r.fitness, r.matches, variance.loop_variance_factor)};
  }
  return verdict;
}
}  // namespace

LoopVerdict verifyLoop(const LoopVerification& job, const std::vector<Keyframe>& keyframes,
                       const LoopClosureConfig& loops, const RegistrationConfig& registration,
                       const VarianceConfig& variance, int threads) {
  Stopwatch verifying;
  LoopVerdict verdict = verified(job, keyframes, loops, registration, variance, threads);
  verdict.attempt.seconds = verifying.elapsed();
  return verdict;
}

std::vector<LoopVerdict> verifyLoops(const std::vector<LoopVerification>& jobs, const std::vector<Keyframe>& keyframes,
                                     const LoopClosureConfig& loops, const RegistrationConfig& registration,
                                     const VarianceConfig& variance, int workers, int threads) {
  // Each registration on the helper too when it runs alone.
  const int each = std::min<size_t>(workers, jobs.size()) <= 1 ? threads : 1;
  std::vector<LoopVerdict> verdicts(jobs.size());
  detail::parallelFor(jobs.size(), workers, [&](size_t j) {
    verdicts[j] = verifyLoop(jobs[j], keyframes, loops, registration, variance, each);
  });
  return verdicts;
}

}  // namespace barymap::frontend
