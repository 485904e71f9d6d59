// Front end: the mapping pipeline, composed of its parts (see mapping.hpp).
#include <barymap/frontend/mapping.hpp>

#include <barymap/backend/optimize.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/io/scan_readers.hpp>

#include <algorithm>
#include <cctype>
#include <filesystem>

#include <future>
#include <stdexcept>

namespace barymap::frontend {

namespace {

// The state of one run: the keyframes and their edges, and the parts that add to them.
class Mapper {
 public:
  Mapper(const MappingConfig& config, MappingResult& out, const std::vector<TimedFix>& fixes)
      : c_(config),
        out_(out),
        fixes_(fixes),
        odometry_(config.registration, config.motion, config.variance),
        loops_(config.loop_closure, config.registration, config.variance) {
    const int n = static_cast<int>(out_.scans.size());
    out_.skipped.assign(n, false);
    out_.skip_reasons.assign(n, "");
    out_.degraded.assign(n, false);
    out_.registrations.assign(n, {});
    out_.solve_options = solveOptions(c_.backend);
  }

  Vector6d velocity() const { return odometry_.velocity(); }

  void skip(int index, const std::string& why) {
    out_.skipped[index] = true;
    out_.skip_reasons[index] = why;
  }

  void addScan(int index, const PreparedScan& scan) {
    const OdometryStep step = odometry_.track(scan.registration, out_.scans[index].time, keyframes_);
    out_.degraded[index] = step.degraded;
    out_.registrations[index] = step;
    const bool first = keyframes_.empty();
    const Eigen::Isometry3d T_kf_scan =
        first ? Eigen::Isometry3d::Identity() : keyframes_.back().T_world.inverse() * step.T_world_scan;
    if (first || isNewKeyframe(T_kf_scan, c_.keyframes))
      addKeyframe(index, step, scan);
    else
      attached_[index] = {static_cast<int>(keyframes_.size()) - 1, T_kf_scan};
  }

  void finish() {
    if (keyframes_.empty()) throw std::runtime_error("no scan could be read and registered");
    if (c_.loop_closure.enabled && c_.loop_closure.recheck_after_optimise) {
      // With the drift closed, earlier keyframes may now lie within the search radius.
      for (int pass = 0; pass < c_.loop_closure.recheck_passes; ++pass) {
        const size_t before = loops_.loops().size();
        for (size_t k = 0; k < keyframes_.size(); ++k) loops_.search(static_cast<int>(k), keyframes_, false, out_.loops);
        if (loops_.loops().size() == before) break;
        optimise(false);
      }
    }
    optimise(true);
    std::vector<double> times;
    for (const ScanFile& s : out_.scans) times.push_back(s.time);
    out_.T_world_scan = scanPoses(keyframes_, attached_, times);
    // World = the first scan's frame (the first readable scan anchors the graph already), or ENU.
    const Eigen::Isometry3d T_first_inv = out_.T_world_scan[0].inverse();
    if (!out_.gnss_used && !T_first_inv.matrix().isIdentity(1e-12)) {
      for (auto& T : out_.T_world_scan) T = T_first_inv * T;
      for (Keyframe& kf : keyframes_) kf.T_world = T_first_inv * kf.T_world;
    }
    // The graph that was solved: without the loops the last solve left out as outliers.
    out_.graph = keyframePoseGraph(keyframes_, odometry_edges_, loops_.loops());
    if (static_cast<int>(last_outliers_.verdicts.size()) == out_.graph.numEdges() && last_outliers_.rejected > 0)
      out_.graph = withoutRejectedEdges(out_.graph, last_outliers_);
    for (const Keyframe& kf : keyframes_) out_.keyframe_scans.push_back(kf.scan);
    out_.stage_seconds["odometry registration"] += odometry_.registrationSeconds();
    out_.stage_seconds["submap"] += odometry_.submapSeconds();
    out_.stage_seconds["loop closure"] += loops_.seconds();
  }

 private:
  void addKeyframe(int scan, const OdometryStep& step, const PreparedScan& prepared) {
    const int k = static_cast<int>(keyframes_.size());
    if (k > 0) {
      Matrix6d information = edgeInformation(c_.variance, step.fitness, 1.0);
      if (step.degenerate) {
        // Along the weak direction the edge is as certain as the motion prior, no more.
        const Eigen::Vector3d d = keyframes_.back().T_world.linear().transpose() * step.weak_direction;
        const double prior_information = 1.0 / std::max(step.prior_radius * step.prior_radius, 1e-4);
        information.topLeftCorner<3, 3>() -= (information(0, 0) - std::min(information(0, 0), prior_information)) * d * d.transpose();
      }
      odometry_edges_.push_back({k - 1, k, keyframes_.back().T_world.inverse() * step.T_world_scan, information});
    }
    keyframes_.push_back({scan, step.T_world_scan, prepared.registration, odometry_.travelled()});
    loops_.addKeyframe(k, keyframes_.back());
    out_.keyframe_map_clouds.push_back(prepared.map_cloud);
    odometry_.submapChanged();
    if (c_.loop_closure.enabled && loops_.search(k, keyframes_, true, out_.loops)) optimise(false);
  }

  // Solves the keyframe graph and moves the keyframes (and the tracking state) to the result.
  void optimise(bool final_solve) {
    if (keyframes_.size() < 2) return;
    Stopwatch watch;
    OptimizeOptions options;
    options.solve = out_.solve_options;
    options.reject_outliers = c_.loop_closure.reject_outliers;  // only loop edges are judged
    options.gnss.lever_arm = Eigen::Vector3d(c_.gnss.lever_x, c_.gnss.lever_y, c_.gnss.lever_z);
    std::vector<GnssFix> fixes;
    if (final_solve && !fixes_.empty()) {
      std::vector<double> times;
      for (const Keyframe& kf : keyframes_) times.push_back(out_.scans[kf.scan].time);
      FixMatches matches = matchFixes(fixes_, times, c_.gnss.max_gap);
      out_.gnss_matched = static_cast<int>(matches.fixes.size());
      out_.gnss_unmatched = matches.unmatched;
      out_.gnss_unmatched_reasons = std::move(matches.unmatched_reasons);
      if (static_cast<int>(matches.fixes.size()) >= options.gnss.min_fixes)
        fixes = std::move(matches.fixes);
      else
        out_.warnings.push_back("only " + std::to_string(matches.fixes.size()) +
                                " GNSS fixes matched a keyframe: the map is not georeferenced");
    }
    const PoseGraph graph = keyframePoseGraph(keyframes_, odometry_edges_, loops_.loops());
    OptimizeResult r = optimize(graph, fixes, options);
    if (options.reject_outliers) {
      out_.outlier_loop_reasons.clear();
      for (int e = 0; e < graph.numEdges(); ++e)
        if (r.outliers.verdicts[e].rejected)
          out_.outlier_loop_reasons.push_back("scan " + std::to_string(graph.nodes()[graph.edges()[e].from].id) +
                                              " - scan " + std::to_string(graph.nodes()[graph.edges()[e].to].id) +
                                              ": " + r.outliers.verdicts[e].reason);
      last_outliers_ = r.outliers;
    }
    if (!fixes.empty()) out_.gnss_used = r.gnss_used;
    ++out_.solves;
    if (r.solve.status == SolveStatus::Failed) {
      out_.warnings.push_back("back-end solve failed: " + r.solve.message);
    } else {
      // The tracking state moves with the last keyframe's correction.
      odometry_.correct(r.solve.T_world_node.back() * keyframes_.back().T_world.inverse());
      for (size_t k = 0; k < keyframes_.size(); ++k) keyframes_[k].T_world = r.solve.T_world_node[k];
      odometry_.submapChanged();
      loops_.keyframesMoved();
      out_.last_solve = std::move(r.solve);
    }
    out_.stage_seconds["back end"] += watch.elapsed();
  }

  const MappingConfig& c_;
  MappingResult& out_;
  const std::vector<TimedFix>& fixes_;
  Odometry odometry_;
  LoopCloser loops_;
  std::vector<Keyframe> keyframes_;
  std::vector<KeyframeEdge> odometry_edges_;
  std::map<int, ScanAttachment> attached_;  // scans that are not keyframes
  OutlierReport last_outliers_;             // of the last solve, over the keyframe graph's edges
};

// A 5-float .bin whose point count happens to divide by 4 would read as KITTI garbage without a
// word: the first .bin scan's bytes say which layout they look like.
void binLayoutWarning(const ScanList& list, int bin_fields, std::vector<std::string>& warnings) {
  for (const ScanFile& f : list.files) {
    std::string ext = std::filesystem::path(f.path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
    if (ext != ".bin") continue;
    try {
      const int likely = io::likelyBinFields(io::readScanBytes(f.path));
      if (likely != 0 && likely != bin_fields)
        warnings.push_back(f.name + " looks like " + std::to_string(likely) + " floats per point" +
                           (likely == 5 ? " (x y z intensity ring: every fifth value is a ring number)" : "") +
                           ", and input.bin_fields is " + std::to_string(bin_fields) + ": set input.bin_fields to " +
                           std::to_string(likely) + " if the scans look wrong");
    } catch (const std::exception&) {
      // Unreadable: the scan itself will be skipped with the reason.
    }
    return;
  }
}

}  // namespace

MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config, const Progress& progress,
                         const std::vector<TimedFix>& fixes) {
  validate(config);
  const FolderScanSource source(scans_dir, config.input.bin_fields);
  return runMapping(source, config, progress, fixes);
}

MappingResult runMapping(const ScanSource& source, const MappingConfig& config, const Progress& progress,
                         const std::vector<TimedFix>& fixes) {
  validate(config);
  MappingResult out;
  const ScanList& list = source.scans();
  if (list.files.empty()) throw std::runtime_error("no scans in " + source.description());
  out.scans = list.files;
  out.warnings = list.warnings;
  out.skipped_entries = list.skipped_entries;
  binLayoutWarning(list, config.input.bin_fields, out.warnings);
  Mapper mapper(config, out, fixes);
  const int n = static_cast<int>(out.scans.size());
  int readable = 0;
  std::string first_error;  // file and reason of the first unreadable scan
  // One scan ahead on a second thread: reading and preprocessing overlap registration.
  // The velocity deskews it: the odometry's latest when the read starts (two scans behind), so
  // the result does not depend on thread timing.
  auto launch = [&](int i) {
    const Vector6d velocity = mapper.velocity();
    return std::async(std::launch::async,
                      [&, i, velocity]() { return prepareScan(source, static_cast<size_t>(i), config, velocity); });
  };
  std::future<PreparedScan> next = launch(0);
  for (int i = 0; i < n; ++i) {
    PreparedScan scan = next.get();
    if (i + 1 < n) next = launch(i + 1);
    out.stage_seconds["read scans (prefetch thread)"] += scan.read_seconds;
    out.stage_seconds["preprocess (prefetch thread)"] += scan.preprocess_seconds;
    out.stage_seconds["covariances (prefetch thread)"] += scan.covariance_seconds;
    out.deskewed_scans += scan.deskewed;
    if (!scan.ok) {
      mapper.skip(i, scan.error);
      if (first_error.empty()) first_error = out.scans[i].name + ": " + scan.error;
    } else {
      ++readable;
      mapper.addScan(i, scan);
    }
    if (progress) progress(i + 1, n);
  }
  if (readable == 0)
    throw std::runtime_error("none of the " + std::to_string(n) + " scans in " + source.description() +
                             " could be read (the first: " + first_error + ")");
  mapper.finish();
  return out;
}

}  // namespace barymap::frontend
