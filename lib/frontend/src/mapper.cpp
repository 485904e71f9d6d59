// Front end (internal): one pass of the mapping pipeline (see mapper.hpp).
#include "mapper.hpp"

#include <barymap/backend/cores.hpp>
#include <barymap/backend/gnss.hpp>
#include <barymap/backend/timing.hpp>

#include <algorithm>
#include <optional>
#include <stdexcept>

namespace barymap::frontend::detail {

using namespace barymap::backend;

int frontendThreads(const ScaleConfig& scale) { return scale.workers > 0 ? scale.workers : maxThreads(); }

Mapper::Mapper(const MappingConfig& config, MappingResult& out, const std::vector<TimedFix>& fixes, int threads)
    : c_(config),
      out_(out),
      fixes_(fixes),
      threads_(threads),
      odometry_(config.registration, config.motion, config.variance, threads),
      loops_(config.loop_closure, config.registration, config.variance, threads) {
  out_.solve_options = solveOptions(c_.backend);
  if (c_.scale.spill_map_clouds) out_.keyframe_map_clouds.spill();
}

void Mapper::skip(int index, const std::string& why) {
  out_.scans[index].skipped = true;
  out_.scans[index].skip_reason = why;
}

void Mapper::addScan(int index, const PreparedScan& scan) {
  const OdometryStep step = odometry_.track(scan.registration, out_.scans[index].file.time, keyframes_);
  out_.scans[index].step = step;
  if (step.previous_speed_jump && last_registered_ >= 0) {
    OdometryStep& previous = out_.scans[last_registered_].step;
    previous.speed_jump = previous.degenerate = true;
  }
  if (!step.degraded) last_registered_ = index;
  const bool first = keyframes_.empty();
  bool forced = false;
  while (!force_from_.empty() && index >= force_from_.front()) force_from_.erase(force_from_.begin()), forced = true;
  const Eigen::Isometry3d T_kf_scan =
      first ? Eigen::Isometry3d::Identity() : keyframes_.back().T_world.inverse() * step.T_world_scan;
  if (first || forced || isNewKeyframe(T_kf_scan, c_.keyframes))
    addKeyframe(index, step, scan);
  else
    attached_[index] = {static_cast<int>(keyframes_.size()) - 1, T_kf_scan};
}

const std::vector<Keyframe>& Mapper::keyframes() {
  settleLoopSearch();
  return keyframes_;
}

void Mapper::adopt(JoinedTracks joined) {
  keyframes_ = std::move(joined.keyframes);
  odometry_edges_ = std::move(joined.edges);
  attached_ = std::move(joined.attached);
  spillBehindSubmap();
  for (size_t k = 0; k < keyframes_.size(); ++k) loops_.addKeyframe(static_cast<int>(k), keyframes_[k]);
  if (!c_.loop_closure.enabled) return;
  loops_.adoptLoops(joined.loops, joined.tried);
  // loop_closure.batch_queries queries are verified at once from the same estimate and their
  // loops solved together. Query by query (1), a batch as wide as the threads stops after a query
  // with a loop and the queries after it wait for the solve, as in the single pass.
  const std::vector<int> queries = loopQueries();
  const bool by_query = c_.loop_closure.batch_queries <= 1;
  const size_t width = by_query ? static_cast<size_t>(threads_) : static_cast<size_t>(c_.loop_closure.batch_queries);
  for (size_t i = 0; i < queries.size();) {
    const std::vector<int> batch(queries.begin() + i, queries.begin() + std::min(queries.size(), i + width));
    const size_t before = loops_.loops().size();
    i += loops_.searchInOrder(batch, keyframes_, true, by_query, out_.loops);
    if (loops_.loops().size() > before) optimise(false);
  }
}

void Mapper::addStageSeconds(MappingResult& out) const {
  out.stage_seconds["odometry registration"] += odometry_.registrationSeconds();
  out.stage_seconds["submap"] += odometry_.submapSeconds();
  out.stage_seconds["loop closure"] += loops_.seconds();
}

void Mapper::recheckLoops() {
  settleLoopSearch();
  if (!c_.loop_closure.enabled || !c_.loop_closure.recheck_after_optimise) return;
  // With the drift closed, earlier keyframes may now lie within the search radius.
  const std::vector<int> queries = loopQueries();
  for (int pass = 0; pass < c_.loop_closure.recheck_passes; ++pass) {
    const size_t before = loops_.loops().size();
    loops_.searchInOrder(queries, keyframes_, false, false, out_.loops);
    if (loops_.loops().size() == before) break;
    optimise(false);
  }
}

void Mapper::finish() {
  settleLoopSearch();
  if (keyframes_.empty()) throw std::runtime_error("no scan could be read and registered");
  recheckLoops();
  optimise(true);
  std::vector<double> times;
  for (const ScanRecord& s : out_.scans) times.push_back(s.file.time);
  std::vector<int> drive_of_scan;
  for (size_t d = 0; d < out_.drives.size(); ++d)
    drive_of_scan.resize(drive_of_scan.size() + out_.drives[d].scans, static_cast<int>(d));
  std::vector<Eigen::Isometry3d> poses = scanPoses(keyframes_, attached_, times, drive_of_scan);
  // World = the first scan's frame (the first readable scan anchors the graph already), or ENU.
  const Eigen::Isometry3d T_first_inv = poses[0].inverse();
  if (!out_.gnss_used && !T_first_inv.matrix().isIdentity(1e-12)) {
    for (auto& T : poses) T = T_first_inv * T;
    for (Keyframe& kf : keyframes_) kf.T_world = T_first_inv * kf.T_world;
  }
  for (size_t i = 0; i < poses.size(); ++i) out_.scans[i].T_world = poses[i];
  // The graph that was solved: without the loops the last solve left out as outliers.
  out_.graph = keyframePoseGraph(keyframes_, odometry_edges_, loops_.loops());
  if (static_cast<int>(last_outliers_.verdicts.size()) == out_.graph.numEdges() && last_outliers_.rejected > 0)
    out_.graph = withoutRejectedEdges(out_.graph, last_outliers_);
  const Eigen::Vector3d lever(c_.gnss.lever_x, c_.gnss.lever_y, c_.gnss.lever_z);
  for (const GnssFix& f : final_fixes_) {
    const int scan = keyframes_[f.node].scan;
    const Eigen::Vector3d d = out_.scans[scan].T_world * lever - f.enu;
    out_.gnss_residuals.push_back({scan, f.enu, f.has_altitude ? d.norm() : d.head<2>().norm()});
  }
  for (size_t k = 0; k < keyframes_.size(); ++k) {
    out_.keyframe_scans.push_back(keyframes_[k].scan);
    out_.scans[keyframes_[k].scan].keyframe = static_cast<int>(k);
  }
  addStageSeconds(out_);
}

// The keyframes loops are searched from (every loop_closure.every_keyframes-th), in order.
std::vector<int> Mapper::loopQueries() const {
  std::vector<int> queries;
  for (size_t k = 0; k < keyframes_.size(); k += c_.loop_closure.every_keyframes)
    queries.push_back(static_cast<int>(k));
  return queries;
}

void Mapper::addKeyframe(int scan, const OdometryStep& step, const PreparedScan& prepared) {
  const int k = static_cast<int>(keyframes_.size());
  std::optional<KeyframeEdge> edge;
  if (k > 0) {
    Matrix6d information = edgeInformation(c_.variance, step.fitness, step.matches, 1.0);
    if (step.degenerate) {
      // Along the weak direction the edge is as certain as the motion prior, no more.
      const Eigen::Vector3d d = keyframes_.back().T_world.linear().transpose() * step.weak_direction;
      const double prior_information = 1.0 / std::max(step.prior_radius * step.prior_radius, 1e-4);
      information.topLeftCorner<3, 3>() -=
          (information(0, 0) - std::min(information(0, 0), prior_information)) * d * d.transpose();
    }
    edge = KeyframeEdge{k - 1, k, keyframes_.back().T_world.inverse() * step.T_world_scan, information};
  }
  // The previous keyframe's loop search is settled first: its solve moves the new keyframe too.
  const Eigen::Isometry3d T_new_old = settleLoopSearch();
  if (edge) odometry_edges_.push_back(*edge);
  Keyframe keyframe;
  keyframe.scan = scan;
  keyframe.T_world = T_new_old * step.T_world_scan;
  keyframe.registration_cloud = prepared.registration;
  keyframe.travelled = odometry_.travelled();
  keyframes_.push_back(std::move(keyframe));
  loops_.addKeyframe(k, keyframes_.back());
  out_.keyframe_map_clouds.push_back(prepared.map_cloud);
  odometry_.submapChanged();
  spillBehindSubmap();
  if (c_.loop_closure.enabled) launchLoopSearch(k);
}

// A keyframe's loop search runs beside the tracking of the scans after it (on the second core)
// and is settled when the next keyframe is made: the search reads only the keyframes, which do
// not change until then, so the result is the same on one thread (deferred) or two.
void Mapper::launchLoopSearch(int k) {
  pending_search_ = Beside<bool>(threads_ > 1, [this, k]() { return loops_.search(k, keyframes_, true, out_.loops); });
}

// Waits for the pending loop search and solves when it accepted a loop; returns the solve's
// correction of the newest keyframe (identity without one).
Eigen::Isometry3d Mapper::settleLoopSearch() {
  if (!pending_search_.pending() || !pending_search_.get()) return Eigen::Isometry3d::Identity();
  return optimise(false);
}

// The registration clouds of the keyframes behind the odometry's submap wait in a temporary file
// (the loop search reads them back): memory then holds a submap's worth, not the map's.
void Mapper::spillBehindSubmap() {
  const size_t keep = static_cast<size_t>(c_.registration.submap_keyframes) + 1;
  if (!c_.scale.spill_registration_clouds || keyframes_.size() <= keep) return;
  if (!registration_spill_)
    registration_spill_ = std::make_shared<SpillFile>("registration clouds", "scale.spill_registration_clouds=false");
  for (; spilled_upto_ < keyframes_.size() - keep; ++spilled_upto_)
    keyframes_[spilled_upto_].spillCloud(registration_spill_);
}

// The fixes matched to keyframes by time for the final solve; none (with a warning) when too few
// match to georeference the map.
std::vector<GnssFix> Mapper::matchedFixes(const OptimizeOptions& options) {
  std::vector<double> times;
  std::vector<int> drives;
  for (const Keyframe& kf : keyframes_) times.push_back(out_.scans[kf.scan].file.time), drives.push_back(kf.drive);
  FixMatches matches = matchFixes(fixes_, times, c_.gnss.max_gap, drives);
  out_.gnss_matched = static_cast<int>(matches.fixes.size());
  out_.gnss_unmatched = matches.unmatched;
  out_.gnss_unmatched_reasons = std::move(matches.unmatched_reasons);
  if (static_cast<int>(matches.fixes.size()) >= options.gnss.min_fixes) return std::move(matches.fixes);
  out_.warnings.push_back("only " + std::to_string(matches.fixes.size()) +
                          " GNSS fixes matched a keyframe: the map is not georeferenced");
  return {};
}

// Solves the keyframe graph and moves the keyframes (and the tracking state) to the result;
// returns the correction of the newest keyframe.
Eigen::Isometry3d Mapper::optimise(bool final_solve) {
  Eigen::Isometry3d T_new_old = Eigen::Isometry3d::Identity();
  if (keyframes_.size() < 2) return T_new_old;
  Stopwatch watch;
  OptimizeOptions options;
  options.solve = out_.solve_options;
  options.reject_outliers = c_.loop_closure.reject_outliers;  // only loop edges are judged
  options.gnss.lever_arm = Eigen::Vector3d(c_.gnss.lever_x, c_.gnss.lever_y, c_.gnss.lever_z);
  const std::vector<GnssFix> fixes = final_solve && !fixes_.empty() ? matchedFixes(options) : std::vector<GnssFix>{};
  const PoseGraph graph = keyframePoseGraph(keyframes_, odometry_edges_, loops_.loops());
  OptimizeResult r = optimize(graph, fixes, options);
  if (options.reject_outliers) {
    out_.outlier_loop_reasons.clear();
    for (int e = 0; e < graph.numEdges(); ++e)
      if (r.outliers.verdicts[e].rejected)
        out_.outlier_loop_reasons.push_back("scan " + std::to_string(graph.nodes()[graph.edges()[e].from].id) +
                                            " - scan " + std::to_string(graph.nodes()[graph.edges()[e].to].id) + ": " +
                                            r.outliers.verdicts[e].reason);
    last_outliers_ = r.outliers;
  }
  if (!fixes.empty()) out_.gnss_used = r.gnss_used;
  if (final_solve && out_.gnss_used) final_fixes_ = fixes;
  ++out_.solves;
  if (r.solve.status == SolveStatus::Failed) {
    out_.warnings.push_back("back-end solve failed: " + r.solve.message);
  } else {
    // The tracking state moves with the last keyframe's correction.
    T_new_old = r.solve.T_world_node.back() * keyframes_.back().T_world.inverse();
    odometry_.correct(T_new_old);
    for (size_t k = 0; k < keyframes_.size(); ++k) keyframes_[k].T_world = r.solve.T_world_node[k];
    odometry_.submapChanged();
    loops_.keyframesMoved();
    out_.last_solve = std::move(r.solve);
  }
  out_.stage_seconds["back end"] += watch.elapsed();
  return T_new_old;
}

ReadCount trackScans(const ScanSource& source, const MappingConfig& config, Mapper& mapper, MappingResult& out,
                     int begin, bool stop_when_forced, const std::function<bool(int)>& counted,
                     const std::function<void()>& scan_done) {
  const int n = static_cast<int>(out.scans.size());
  ReadCount count;
  // One scan ahead: reading and preprocessing overlap registration. The velocity deskews it: the
  // odometry's latest when the read starts (two scans behind), so the result does not depend on
  // thread timing.
  const auto launch = [&](int i) {
    const Vector6d velocity = mapper.velocity();
    return Beside<PreparedScan>(
        true, [&, i, velocity]() { return prepareScan(source, static_cast<size_t>(i), config, velocity); });
  };
  Beside<PreparedScan> next = launch(begin);
  for (int i = begin; i < n; ++i) {
    PreparedScan scan = next.get();
    if (i + 1 < n) next = launch(i + 1);
    out.stage_seconds["read scans (prefetch thread)"] += scan.read_seconds;
    out.stage_seconds["preprocess (prefetch thread)"] += scan.preprocess_seconds;
    out.stage_seconds["covariances (prefetch thread)"] += scan.covariance_seconds;
    const bool own = counted(i);
    if (own) out.deskewed_scans += scan.deskewed;
    if (!scan.ok) {
      mapper.skip(i, scan.error);
      if (own && count.first_error.empty()) count.first_error = out.scans[i].file.name + ": " + scan.error;
    } else {
      count.readable += own;
      mapper.addScan(i, scan);
    }
    count.last = i;
    if (own && scan_done) scan_done();
    if (stop_when_forced && mapper.forcedAll()) break;
  }
  return count;
}

}  // namespace barymap::frontend::detail
