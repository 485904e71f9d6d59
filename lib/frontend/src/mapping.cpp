// Front end: the mapping pipeline.
#include <barymap/frontend/mapping.hpp>
#include <barymap/frontend/loop_candidates.hpp>
#include <barymap/frontend/registration.hpp>

#include <barymap/backend/outliers.hpp>
#include <barymap/backend/se3.hpp>

#include <algorithm>
#include <chrono>
#include <future>
#include <cmath>
#include <set>
#include <stdexcept>

namespace barymap::frontend {

namespace {

class StageClock {
 public:
  explicit StageClock(std::map<std::string, double>& sink, const char* name)
      : sink_(sink), name_(name), t0_(std::chrono::steady_clock::now()) {}
  ~StageClock() { sink_[name_] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

 private:
  std::map<std::string, double>& sink_;
  const char* name_;
  std::chrono::steady_clock::time_point t0_;
};

Matrix6d edgeInformation(const VarianceConfig& v, double fitness, double factor) {
  const double st2 = factor * std::max(v.min_translation_variance, v.translation_scale * fitness);
  const double sr2 = st2 * v.rotation_per_translation;
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << 1 / st2, 1 / st2, 1 / st2, 1 / sr2, 1 / sr2, 1 / sr2;
  return info;
}

Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(a.linear()).slerp(s, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  T.translation() = (1 - s) * a.translation() + s * b.translation();
  return T;
}

// Everything about one scan that does not depend on the others: read, cropped, voxelised (for
// registration, with covariances, and for the map). Done on a second thread, one scan ahead.
struct PreparedScan {
  bool ok = false;
  std::string error;
  RegistrationCloud registration;
  Cloud::Ptr map_cloud;
  double read_seconds = 0, preprocess_seconds = 0, covariance_seconds = 0;
};

PreparedScan prepareScan(const std::string& path, const MappingConfig& c) {
  PreparedScan p;
  auto t0 = std::chrono::steady_clock::now();
  auto lap = [&t0]() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - t0).count();
    t0 = now;
    return s;
  };
  Cloud raw;
  p.ok = readScan(path, raw, p.error);
  p.read_seconds = lap();
  if (!p.ok) return p;
  const Cloud::Ptr cropped = cropRange(raw, c.input.min_range, c.input.max_range);
  Cloud::Ptr reg_cloud = voxelDownsample(*cropped, c.preprocess.voxel_size);
  if (c.preprocess.outlier_removal)
    reg_cloud = removeOutliers(*reg_cloud, c.preprocess.outlier_neighbors, c.preprocess.outlier_stddev);
  p.map_cloud = voxelDownsample(*cropped, c.map.voxel_size);
  p.preprocess_seconds = lap();
  if (reg_cloud->size() < 20) {
    p.ok = false;
    p.error = "fewer than 20 points after preprocessing";
    return p;
  }
  p.registration = prepareCloud(reg_cloud, c.registration.covariance_neighbors);
  p.covariance_seconds = lap();
  return p;
}

struct Keyframe {
  int scan = 0;
  Eigen::Isometry3d T_world = Eigen::Isometry3d::Identity();
  RegistrationCloud registration_cloud;  // voxelised with covariances, keyframe frame
  double travelled = 0.0;         // path length at this keyframe
};

struct LoopEdge {
  int kf_a, kf_b;
  Eigen::Isometry3d T_a_b;
  Matrix6d information;
};

// The incremental mapper: owns the state of one run.
class Mapper {
 public:
  Mapper(const MappingConfig& config, MappingResult& out) : c_(config), out_(out), odometry_(config.registration) {}

  void addScan(int index, const PreparedScan& scan) {
    const RegistrationCloud& prepared = scan.registration;
    Eigen::Isometry3d T_world = Eigen::Isometry3d::Identity();
    double fitness = c_.variance.min_translation_variance;
    if (!keyframes_.empty()) {
      // Constant velocity as a twist per second, so a skipped scan (a longer gap) is predicted too.
      const double dt = out_.scans[index].time - last_time_;
      const Eigen::Isometry3d guess = last_pose_ * expSE3(velocity_ * (dt > 0 ? dt : 0.0));
      ensureSubmap();
      StageClock clock(out_.stage_seconds, "odometry registration");
      const RegistrationCloud source = subsampleCloud(prepared, c_.registration.max_source_points);
      RegistrationResult r = odometry_.align(source, guess, !has_velocity_);
      const auto distance = [](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
        return (a.inverse() * b).translation().norm();
      };
      const double gate = c_.registration.step_gate;
      if (has_velocity_ && (!r.converged || distance(guess, r.T_target_source) > gate)) {
        // The result disagrees with the motion model: retry from the previous pose. Two starts that
        // converge to the same pose are trusted (the motion changed); otherwise the scan is degraded.
        const RegistrationResult retry = odometry_.align(source, last_pose_);
        if (retry.converged && distance(guess, retry.T_target_source) <= gate) r = retry;
        else if (retry.converged && r.converged && distance(r.T_target_source, retry.T_target_source) <= 0.5 * gate)
          r = retry.fitness < r.fitness ? retry : r;
        else r.converged = false;
      }
      if (r.converged) {
        T_world = r.T_target_source;
        fitness = r.fitness;
      } else {
        T_world = guess;
        fitness = 10 * c_.loop_closure.max_fitness;  // a weak edge
        out_.degraded[index] = true;
      }
      if (dt > 0) {
        velocity_ = logSE3(last_pose_.inverse() * T_world) / dt;
        has_velocity_ = true;
      }
    }
    travelled_ += (T_world.translation() - last_pose_.translation()).norm();  // 0 for the first scan
    last_pose_ = T_world;
    last_time_ = out_.scans[index].time;
    const bool first = keyframes_.empty();
    const Eigen::Isometry3d from_kf = first ? Eigen::Isometry3d::Identity() : keyframes_.back().T_world.inverse() * T_world;
    if (first || isNewKeyframe(from_kf, c_.keyframes)) {
      addKeyframe(index, T_world, prepared, scan.map_cloud, fitness);
    } else {
      reference_kf_[index] = static_cast<int>(keyframes_.size()) - 1;
      T_kf_scan_[index] = from_kf;
    }
  }

  void markSkipped(int index, const std::string& why) {
    out_.skipped[index] = true;
    out_.skip_reasons[index] = why;
  }

  void setFixes(const std::vector<TimedFix>& fixes) { fixes_ = fixes; }

  void finish() {
    if (keyframes_.empty()) throw std::runtime_error("no scan could be read and registered");
    if (c_.loop_closure.enabled && c_.loop_closure.recheck_after_optimise) {
      // With the drift closed, earlier keyframes may now lie within the search radius.
      for (int pass = 0; pass < 2; ++pass) {
        const size_t before = loops_.size();
        for (size_t k = 0; k < keyframes_.size(); ++k) searchLoops(static_cast<int>(k), false);
        if (loops_.size() == before) break;
        optimise();
      }
    }
    optimise(true);
    // Per-scan poses.
    const int n = static_cast<int>(out_.scans.size());
    out_.T_world_scan.assign(n, Eigen::Isometry3d::Identity());
    std::vector<bool> known(n, false);
    for (const Keyframe& kf : keyframes_) out_.T_world_scan[kf.scan] = kf.T_world, known[kf.scan] = true;
    for (const auto& [scan, kf] : reference_kf_) {
      out_.T_world_scan[scan] = keyframes_[kf].T_world * T_kf_scan_[scan];
      known[scan] = true;
    }
    for (int i = 0; i < n; ++i) {
      if (known[i]) continue;
      int a = i - 1, b = i + 1;
      while (a >= 0 && !known[a]) --a;
      while (b < n && !known[b]) ++b;
      if (a < 0 && b >= n) continue;
      if (a < 0) out_.T_world_scan[i] = out_.T_world_scan[b];
      else if (b >= n) out_.T_world_scan[i] = out_.T_world_scan[a];
      else {
        const double ta = out_.scans[a].time, tb = out_.scans[b].time, t = out_.scans[i].time;
        const double s = tb > ta ? std::clamp((t - ta) / (tb - ta), 0.0, 1.0) : double(i - a) / (b - a);
        out_.T_world_scan[i] = interpolate(out_.T_world_scan[a], out_.T_world_scan[b], s);
      }
    }
    // World = the first scan's frame (the first readable scan anchors the graph already), or ENU.
    const Eigen::Isometry3d T_first_inv = out_.T_world_scan[0].inverse();
    if (!out_.gnss_used && !T_first_inv.matrix().isIdentity(1e-12)) {
      for (auto& T : out_.T_world_scan) T = T_first_inv * T;
      for (Keyframe& kf : keyframes_) kf.T_world = T_first_inv * kf.T_world;
    }
    // The graph that was solved: without the loops the last solve left out as outliers.
    out_.graph = buildGraph();
    if (static_cast<int>(last_outliers_.verdicts.size()) == out_.graph.numEdges() && last_outliers_.rejected > 0)
      out_.graph = withoutRejectedEdges(out_.graph, last_outliers_);
    for (const Keyframe& kf : keyframes_) out_.keyframe_scans.push_back(kf.scan);
  }

  void setScanCount(int n) {
    out_.skipped.assign(n, false);
    out_.skip_reasons.assign(n, "");
    out_.degraded.assign(n, false);
  }

 private:
  void addKeyframe(int scan, const Eigen::Isometry3d& T_world, const RegistrationCloud& reg_cloud,
                   const Cloud::Ptr& map_cloud, double fitness) {
    if (!keyframes_.empty()) {
      odometry_edges_.push_back({static_cast<int>(keyframes_.size()) - 1, static_cast<int>(keyframes_.size()),
                                 keyframes_.back().T_world.inverse() * T_world,
                                 edgeInformation(c_.variance, fitness, 1.0)});
    }
    keyframes_.push_back({scan, T_world, reg_cloud, travelled_});
    if (!index_stale_) index_.insert(static_cast<int>(keyframes_.size()) - 1, T_world.translation(), travelled_);
    out_.keyframe_map_clouds.push_back(map_cloud);
    submap_dirty_ = true;
    if (c_.loop_closure.enabled && searchLoops(static_cast<int>(keyframes_.size()) - 1, true)) optimise();
  }

  void ensureSubmap() {
    if (!submap_dirty_) return;
    StageClock clock(out_.stage_seconds, "submap");
    RegistrationCloud submap;
    const int n = static_cast<int>(keyframes_.size());
    for (int k = std::max(0, n - c_.registration.submap_keyframes); k < n; ++k)
      appendCloud(submap, transformedCloud(keyframes_[k].registration_cloud, keyframes_[k].T_world));
    odometry_.setTarget(submap);
    submap_dirty_ = false;
  }

  // Tries loop candidates for keyframe q; returns true when one was accepted.
  bool searchLoops(int q, bool online) {
    StageClock clock(out_.stage_seconds, "loop closure");
    const LoopClosureConfig& lc = c_.loop_closure;
    if (q % lc.every_keyframes != 0) return false;
    const Keyframe& query = keyframes_[q];
    // Online, the estimate may have drifted by metres: the full radius. Once optimised, a
    // candidate farther than the loop offset allows cannot pass, so it is not tried.
    const double radius = online ? lc.search_radius : std::min(lc.search_radius, lc.max_offset + 0.5);
    if (index_stale_) {
      index_.clear();
      for (size_t k = 0; k < keyframes_.size(); ++k)
        index_.insert(static_cast<int>(k), keyframes_[k].T_world.translation(), keyframes_[k].travelled);
      index_stale_ = false;
    }
    const auto candidates = index_.query(query.T_world.translation(), query.travelled, radius, lc.min_travel_gap,
                                         lc.max_candidates, [&](int k) { return k >= q || tried_.count({k, q}) > 0; });
    bool accepted_any = false;
    for (const auto& [distance, k] : candidates) {
      tried_.insert({k, q});
      RegistrationCloud target;
      for (int m = std::max(0, k - lc.submap_half_window); m <= std::min(q - 1, k + lc.submap_half_window); ++m)
        if (query.travelled - keyframes_[m].travelled >= lc.min_travel_gap)
          appendCloud(target, transformedCloud(keyframes_[m].registration_cloud, keyframes_[m].T_world));
      LoopAttempt attempt;
      attempt.query_scan = query.scan;
      attempt.candidate_scan = keyframes_[k].scan;
      attempt.distance = distance;
      if (target.points->size() < 50) {
        attempt.reason = "target submap too small";
        out_.loops.push_back(attempt);
        continue;
      }
      Registration reg(c_.registration);
      reg.setTarget(target);
      const RegistrationResult r =
          reg.align(subsampleCloud(query.registration_cloud, 2 * c_.registration.max_source_points), query.T_world);
      const Eigen::Isometry3d T_k_q = keyframes_[k].T_world.inverse() * r.T_target_source;
      attempt.fitness = r.fitness;
      attempt.inlier_ratio = r.inlier_ratio;
      attempt.offset = T_k_q.translation().norm();
      if (!r.converged) attempt.reason = "registration did not converge";
      else if (r.fitness > lc.max_fitness) attempt.reason = "fitness above loop_closure.max_fitness";
      else if (r.inlier_ratio < 0.3) attempt.reason = "fewer than 30% of points matched";
      else if (attempt.offset > lc.max_offset) attempt.reason = "offset above loop_closure.max_offset";
      else {
        attempt.accepted = true;
        loops_.push_back({k, q, T_k_q, edgeInformation(c_.variance, r.fitness, c_.variance.loop_variance_factor)});
        accepted_any = true;
      }
      out_.loops.push_back(attempt);
    }
    return accepted_any;
  }

  PoseGraph buildGraph() const {
    PoseGraph g;
    for (const Keyframe& kf : keyframes_) g.addNode(kf.scan, kf.T_world);
    for (const LoopEdge& e : odometry_edges_)
      g.addEdge(keyframes_[e.kf_a].scan, keyframes_[e.kf_b].scan, e.T_a_b, e.information, EdgeKind::Odometry);
    for (const LoopEdge& e : loops_)
      g.addEdge(keyframes_[e.kf_a].scan, keyframes_[e.kf_b].scan, e.T_a_b, e.information, EdgeKind::Loop);
    return g;
  }

  // Fixes matched to keyframes by time (nearest keyframe within gnss.max_gap).
  std::vector<GnssFix> matchFixes() {
    std::vector<GnssFix> matched;
    out_.gnss_matched = out_.gnss_unmatched = 0;
    out_.gnss_unmatched_reasons.clear();
    std::vector<double> times;
    for (const Keyframe& kf : keyframes_) times.push_back(out_.scans[kf.scan].time);
    for (const TimedFix& t : fixes_) {
      const auto it = std::lower_bound(times.begin(), times.end(), t.time);
      int best = -1;
      double gap = c_.gnss.max_gap;
      for (auto c : {it, it == times.begin() ? it : it - 1}) {
        if (c == times.end()) continue;
        const double d = std::abs(*c - t.time);
        if (d <= gap) gap = d, best = static_cast<int>(c - times.begin());
      }
      if (best < 0) {
        ++out_.gnss_unmatched;
        const bool outside = times.empty() || t.time < times.front() - c_.gnss.max_gap || t.time > times.back() + c_.gnss.max_gap;
        out_.gnss_unmatched_reasons.push_back("line " + std::to_string(t.line) +
                                              (outside ? ": time outside the scans' time range"
                                                       : ": no keyframe within gnss.max_gap"));
        continue;
      }
      GnssFix f = t.fix;
      f.node = best;
      matched.push_back(f);
      ++out_.gnss_matched;
    }
    return matched;
  }

  void optimise(bool final_solve = false) {
    if (keyframes_.size() < 2) return;
    StageClock clock(out_.stage_seconds, "back end");
    PoseGraph g = buildGraph();
    if (c_.loop_closure.reject_outliers) {
      // Only loop edges are judged (chain edges are kept by the back end's rule).
      const OutlierReport outliers = findOutlierEdges(g);
      out_.outlier_loop_reasons.clear();
      for (int e = 0; e < g.numEdges(); ++e)
        if (outliers.verdicts[e].rejected)
          out_.outlier_loop_reasons.push_back("scan " + std::to_string(g.nodes()[g.edges()[e].from].id) + " - scan " +
                                              std::to_string(g.nodes()[g.edges()[e].to].id) + ": " +
                                              outliers.verdicts[e].reason);
      if (outliers.rejected > 0) g = withoutRejectedEdges(g, outliers);
      last_outliers_ = outliers;
    }
    SolveOptions options;
    options.mode = parseMode(c_.backend.mode);
    options.refine_iterations = c_.backend.refine_iterations;
    options.frame_prior_rounds = c_.backend.frame_prior_rounds;
    SolveResult r;
    std::vector<GnssFix> matched;
    if (final_solve && !fixes_.empty()) matched = matchFixes();
    GnssOptions gnss_options;
    gnss_options.lever_arm = Eigen::Vector3d(c_.gnss.lever_x, c_.gnss.lever_y, c_.gnss.lever_z);
    if (static_cast<int>(matched.size()) >= gnss_options.min_fixes) {
      r = solveWithGnss(g, matched, options, gnss_options);
      out_.gnss_used = r.status != SolveStatus::Failed;
    } else {
      if (final_solve && !fixes_.empty())
        out_.warnings.push_back("only " + std::to_string(matched.size()) +
                                " GNSS fixes matched a keyframe: the map is not georeferenced");
      r = solve(g, options);
    }
    ++out_.solves;
    if (r.status == SolveStatus::Failed) {
      out_.warnings.push_back("back-end solve failed: " + r.message);
      return;
    }
    // Carry the tracking state along with the last keyframe's correction.
    const Eigen::Isometry3d correction = r.T_world_node.back() * keyframes_.back().T_world.inverse();
    for (size_t k = 0; k < keyframes_.size(); ++k) keyframes_[k].T_world = r.T_world_node[k];
    last_pose_ = correction * last_pose_;
    submap_dirty_ = true;
    index_stale_ = true;
    out_.last_solve = std::move(r);
  }

  const MappingConfig& c_;
  MappingResult& out_;
  Registration odometry_;
  std::vector<Keyframe> keyframes_;
  std::vector<LoopEdge> odometry_edges_, loops_;
  std::map<int, int> reference_kf_;
  std::map<int, Eigen::Isometry3d> T_kf_scan_;
  std::set<std::pair<int, int>> tried_;
  Eigen::Isometry3d last_pose_ = Eigen::Isometry3d::Identity();
  Vector6d velocity_ = Vector6d::Zero();  // twist per second, [translation; rotation]
  double last_time_ = 0.0;
  double travelled_ = 0.0;
  bool submap_dirty_ = true;
  bool has_velocity_ = false;
  LoopCandidateIndex index_{c_.loop_closure.search_radius};
  bool index_stale_ = false;
  std::vector<TimedFix> fixes_;
  OutlierReport last_outliers_;  // of the last solve, over buildGraph()'s edges
};

}  // namespace

MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config, const Progress& progress,
                         const std::vector<TimedFix>& fixes) {
  validate(config);
  MappingResult out;
  ScanList list = listScans(scans_dir);
  out.scans = list.files;
  out.warnings = list.warnings;
  Mapper mapper(config, out);
  mapper.setFixes(fixes);
  const int n = static_cast<int>(out.scans.size());
  mapper.setScanCount(n);
  int readable = 0;
  std::string first_error;  // file and reason of the first unreadable scan
  // One scan ahead on a second thread: reading and preprocessing overlap registration.
  auto launch = [&](int i) {
    return std::async(std::launch::async, [&, i]() { return prepareScan(out.scans[i].path, config); });
  };
  std::future<PreparedScan> next = launch(0);
  for (int i = 0; i < n; ++i) {
    PreparedScan scan = next.get();
    if (i + 1 < n) next = launch(i + 1);
    out.stage_seconds["read scans (prefetch thread)"] += scan.read_seconds;
    out.stage_seconds["preprocess (prefetch thread)"] += scan.preprocess_seconds;
    out.stage_seconds["covariances (prefetch thread)"] += scan.covariance_seconds;
    if (!scan.ok) {
      mapper.markSkipped(i, scan.error);
      if (first_error.empty()) first_error = out.scans[i].path + ": " + scan.error;
    } else {
      ++readable;
      mapper.addScan(i, scan);
    }
    if (progress) progress(i + 1, n);
  }
  if (readable == 0)
    throw std::runtime_error("none of the " + std::to_string(n) + " scans in '" + scans_dir +
                             "' could be read (the first: " + first_error + ")");
  mapper.finish();
  return out;
}

}  // namespace barymap::frontend
