// Front end: the mapping pipeline, composed of its parts (see mapping.hpp).
#include <barymap/frontend/mapping.hpp>

#include <barymap/backend/cores.hpp>
#include <barymap/backend/gnss.hpp>
#include <barymap/backend/optimize.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/frontend/fragment.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/io/scan_readers.hpp>

#include "chunks.hpp"
#include "spill_file.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include <atomic>
#include <exception>
#include <future>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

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
        loops_(config.loop_closure, config.registration, config.variance),
        threads_(config.scale.workers > 0 ? config.scale.workers : availableCores()) {
    const int n = static_cast<int>(out_.scans.size());
    out_.skipped.assign(n, false);
    out_.skip_reasons.assign(n, "");
    out_.degraded.assign(n, false);
    out_.registrations.assign(n, {});
    out_.solve_options = solveOptions(c_.backend);
    if (c_.scale.spill_map_clouds) out_.keyframe_map_clouds.spill();
    odometry_.setThreads(threads_);
    loops_.setRegistrationThreads(threads_);
  }

  // A chunk's mapper shares the cores with the other chunks' (one thread each).
  void setOdometryThreads(int threads) { odometry_.setThreads(threads); }

  Vector6d velocity() const { return odometry_.velocity(); }

  void skip(int index, const std::string& why) {
    out_.skipped[index] = true;
    out_.skip_reasons[index] = why;
  }

  // The first scan added at or after each of these indices becomes a keyframe (a chunk's ends).
  void forceKeyframes(std::vector<int> from) { force_from_ = std::move(from); }
  bool forcedAll() const { return force_from_.empty(); }

  void addScan(int index, const PreparedScan& scan) {
    const OdometryStep step = odometry_.track(scan.registration, out_.scans[index].time, keyframes_);
    out_.degraded[index] = step.degraded;
    out_.registrations[index] = step;
    if (step.previous_speed_jump && last_registered_ >= 0) {
      OdometryStep& previous = out_.registrations[last_registered_];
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

  const std::vector<Keyframe>& keyframes() {
    settleLoopSearch();
    return keyframes_;
  }
  const std::vector<KeyframeEdge>& odometryEdges() const { return odometry_edges_; }
  const std::map<int, ScanAttachment>& attached() const { return attached_; }

  // Keyframes tracked elsewhere (chunks, joined): their loops are searched in keyframe order, as
  // the sequential run searches them while tracking, each accepted one followed by a solve.
  void adopt(std::vector<Keyframe> keyframes, std::vector<KeyframeEdge> edges, std::map<int, ScanAttachment> attached) {
    keyframes_ = std::move(keyframes);
    odometry_edges_ = std::move(edges);
    attached_ = std::move(attached);
    spillBehindSubmap();
    for (size_t k = 0; k < keyframes_.size(); ++k) loops_.addKeyframe(static_cast<int>(k), keyframes_[k]);
    if (!c_.loop_closure.enabled) return;
    // A batch of queries is registered at once; the search stops after a query with a loop, and
    // the queries after it wait for the solve, so the result is the one query by query.
    const std::vector<int> queries = loopQueries();
    for (size_t i = 0; i < queries.size();) {
      const std::vector<int> batch(queries.begin() + i,
                                   queries.begin() + std::min(queries.size(), i + static_cast<size_t>(threads_)));
      const size_t before = loops_.loops().size();
      i += loops_.searchInOrder(batch, keyframes_, true, true, threads_, out_.loops);
      if (loops_.loops().size() > before) optimise(false);
    }
  }

  void addStageSeconds(MappingResult& out) const {
    out.stage_seconds["odometry registration"] += odometry_.registrationSeconds();
    out.stage_seconds["submap"] += odometry_.submapSeconds();
  }

  void finish() {
    settleLoopSearch();
    if (keyframes_.empty()) throw std::runtime_error("no scan could be read and registered");
    if (c_.loop_closure.enabled && c_.loop_closure.recheck_after_optimise) {
      // With the drift closed, earlier keyframes may now lie within the search radius.
      const std::vector<int> queries = loopQueries();
      for (int pass = 0; pass < c_.loop_closure.recheck_passes; ++pass) {
        const size_t before = loops_.loops().size();
        loops_.searchInOrder(queries, keyframes_, false, false, threads_, out_.loops);
        if (loops_.loops().size() == before) break;
        optimise(false);
      }
    }
    optimise(true);
    std::vector<double> times;
    for (const ScanFile& s : out_.scans) times.push_back(s.time);
    std::vector<int> drive_of_scan;
    for (size_t d = 0; d < out_.drives.size(); ++d)
      drive_of_scan.resize(drive_of_scan.size() + out_.drives[d].scans, static_cast<int>(d));
    out_.T_world_scan = scanPoses(keyframes_, attached_, times, drive_of_scan);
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
    addStageSeconds(out_);
    out_.stage_seconds["loop closure"] += loops_.seconds();
  }

 private:
  // The keyframes loops are searched from (every loop_closure.every_keyframes-th), in order.
  std::vector<int> loopQueries() const {
    std::vector<int> queries;
    for (size_t k = 0; k < keyframes_.size(); k += c_.loop_closure.every_keyframes)
      queries.push_back(static_cast<int>(k));
    return queries;
  }

  void addKeyframe(int scan, const OdometryStep& step, const PreparedScan& prepared) {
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
  void launchLoopSearch(int k) {
    const auto search = [this, k]() { return loops_.search(k, keyframes_, true, out_.loops); };
    pending_search_ = std::async(threads_ > 1 ? std::launch::async : std::launch::deferred, search);
  }

  // Waits for the pending loop search and solves when it accepted a loop; returns the solve's
  // correction of the newest keyframe (identity without one).
  Eigen::Isometry3d settleLoopSearch() {
    if (!pending_search_.valid() || !pending_search_.get()) return Eigen::Isometry3d::Identity();
    return optimise(false);
  }

  // The registration clouds of the keyframes behind the odometry's submap wait in a temporary file
  // (the loop search reads them back): memory then holds a submap's worth, not the map's.
  void spillBehindSubmap() {
    const size_t keep = static_cast<size_t>(c_.registration.submap_keyframes) + 1;
    if (!c_.scale.spill_registration_clouds || keyframes_.size() <= keep) return;
    if (!registration_spill_)
      registration_spill_ = std::make_shared<detail::SpillFile>("scale.spill_registration_clouds");
    for (; spilled_upto_ < keyframes_.size() - keep; ++spilled_upto_)
      keyframes_[spilled_upto_].spillCloud(registration_spill_);
  }

  // Solves the keyframe graph and moves the keyframes (and the tracking state) to the result;
  // returns the correction of the newest keyframe.
  Eigen::Isometry3d optimise(bool final_solve) {
    Eigen::Isometry3d T_new_old = Eigen::Isometry3d::Identity();
    if (keyframes_.size() < 2) return T_new_old;
    Stopwatch watch;
    OptimizeOptions options;
    options.solve = out_.solve_options;
    options.reject_outliers = c_.loop_closure.reject_outliers;  // only loop edges are judged
    options.gnss.lever_arm = Eigen::Vector3d(c_.gnss.lever_x, c_.gnss.lever_y, c_.gnss.lever_z);
    std::vector<GnssFix> fixes;
    if (final_solve && !fixes_.empty()) {
      std::vector<double> times;
      std::vector<int> drives;
      for (const Keyframe& kf : keyframes_) times.push_back(out_.scans[kf.scan].time), drives.push_back(kf.drive);
      FixMatches matches = matchFixes(fixes_, times, c_.gnss.max_gap, drives);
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

  const MappingConfig& c_;
  MappingResult& out_;
  const std::vector<TimedFix>& fixes_;
  Odometry odometry_;
  LoopCloser loops_;
  std::vector<Keyframe> keyframes_;
  std::vector<KeyframeEdge> odometry_edges_;
  std::map<int, ScanAttachment> attached_;  // scans that are not keyframes
  std::vector<int> force_from_;
  int last_registered_ = -1;     // the last scan odometry registered (not degraded)
  int threads_;                  // loop registrations at once (rechecks, chunked runs)
  OutlierReport last_outliers_;  // of the last solve, over the keyframe graph's edges
  std::shared_ptr<detail::SpillFile> registration_spill_;
  size_t spilled_upto_ = 0;           // keyframes before it have their registration cloud spilled
  std::future<bool> pending_search_;  // last: destroyed (waited for) before what it reads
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

// Reads, prepares and tracks scans from `begin` until the end or until the mapper has made
// every keyframe it was told to force. `counted(i)`: scan i is this run's own (progress,
// counts); the others are a chunk's warm-up.
ReadCount trackScans(const ScanSource& source, const MappingConfig& config, Mapper& mapper, MappingResult& out,
                     int begin, bool stop_when_forced, const std::function<bool(int)>& counted,
                     const std::function<void()>& scan_done) {
  const int n = static_cast<int>(out.scans.size());
  ReadCount count;
  // One scan ahead on a second thread: reading and preprocessing overlap registration.
  // The velocity deskews it: the odometry's latest when the read starts (two scans behind), so
  // the result does not depend on thread timing.
  auto launch = [&](int i) {
    const Vector6d velocity = mapper.velocity();
    return std::async(std::launch::async,
                      [&, i, velocity]() { return prepareScan(source, static_cast<size_t>(i), config, velocity); });
  };
  std::future<PreparedScan> next = launch(begin);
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
      if (own && count.first_error.empty()) count.first_error = out.scans[i].name + ": " + scan.error;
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

std::vector<Chunk> cutChunks(int n, const ScaleConfig& scale) {
  std::vector<Chunk> chunks;
  for (int own = 0; own < n; own += scale.chunk_scans) {
    // A short remainder joins the chunk before it.
    const int end = n - own < scale.chunk_scans * 3 / 2 ? n : own + scale.chunk_scans;
    chunks.push_back({std::max(0, own - scale.chunk_overlap), own, end});
    if (end == n) break;
  }
  return chunks;
}

}  // namespace

namespace detail {

ChunkTrack trackChunk(const ScanSource& source, const MappingConfig& config, const Chunk& chunk,
                      const std::function<void()>& scan_done) {
  ChunkTrack t;
  t.part.scans = source.scans().files;
  const int n = static_cast<int>(t.part.scans.size());
  MappingConfig odometry_only = config;
  odometry_only.loop_closure.enabled = false;
  const std::vector<TimedFix> no_fixes;
  Mapper mapper(odometry_only, t.part, no_fixes);
  mapper.setOdometryThreads(1);
  std::vector<int> force = {chunk.own};
  if (chunk.end < n) force.push_back(chunk.end);
  mapper.forceKeyframes(force);
  t.count = trackScans(
      source, config, mapper, t.part, chunk.begin, chunk.end < n,
      [&](int i) { return i >= chunk.own && i < chunk.end; }, scan_done);
  t.ended = chunk.end < n && mapper.forcedAll();
  mapper.addStageSeconds(t.part);
  t.keyframes = mapper.keyframes();
  t.edges = mapper.odometryEdges();
  t.attached = mapper.attached();
  return t;
}

// Joins the chunks' tracks into one trajectory in the first chunk's frame: each chunk is moved
// onto the keyframe it shares with the one before (that chunk's end keyframe, registered by its
// odometry), and the records of the scans each one owns are copied into `out`. The tracks are
// of one drive whose scans start at `scan_offset` in `out` (a merge of several drives).
void joinChunks(std::vector<ChunkTrack>& tracks, MappingResult& out, std::vector<Keyframe>& keyframes,
                std::vector<KeyframeEdge>& edges, std::map<int, ScanAttachment>& attached, int scan_offset = 0,
                int drive = 0) {
  int shared = -1;   // global index of the previous chunk's end keyframe
  int own_from = 0;  // the first scan the next chunk owns (of the drive)
  for (size_t j = 0; j < tracks.size(); ++j) {
    ChunkTrack& t = tracks[j];
    for (int i = own_from; i <= t.count.last; ++i) {
      out.skipped[scan_offset + i] = t.part.skipped[i];
      out.skip_reasons[scan_offset + i] = t.part.skip_reasons[i];
      out.degraded[scan_offset + i] = t.part.degraded[i];
      out.registrations[scan_offset + i] = t.part.registrations[i];
    }
    for (const auto& [name, seconds] : t.part.stage_seconds) out.stage_seconds[name] += seconds;
    out.deskewed_scans += t.part.deskewed_scans;
    // The chunk's first kept keyframe: the one it shares with the chunk before, or its first own.
    const int first_scan = shared >= 0 ? keyframes[shared].scan - scan_offset : own_from;
    int first = 0;
    while (first < static_cast<int>(t.keyframes.size()) && t.keyframes[first].scan < first_scan) ++first;
    if (first == static_cast<int>(t.keyframes.size())) {
      if (shared >= 0)
        throw std::runtime_error("chunk " + std::to_string(j + 1) + " lost track of the scan that joins it to chunk " +
                                 std::to_string(j) + ": map without scale.chunk_scans");
      own_from = t.count.last + 1;
      continue;
    }
    Eigen::Isometry3d T_global_local = Eigen::Isometry3d::Identity();
    double travel_offset = 0.0;
    std::vector<int> global(t.keyframes.size(), -1);
    if (shared >= 0) {
      if (t.keyframes[first].scan != keyframes[shared].scan - scan_offset)
        throw std::runtime_error("chunks " + std::to_string(j) + " and " + std::to_string(j + 1) +
                                 " do not start and end at the same scan (" + out.scans[keyframes[shared].scan].name +
                                 ", " + out.scans[scan_offset + t.keyframes[first].scan].name +
                                 "): map without scale.chunk_scans");
      T_global_local = keyframes[shared].T_world * t.keyframes[first].T_world.inverse();
      travel_offset = keyframes[shared].travelled - t.keyframes[first].travelled;
      global[first] = shared;
    }
    for (size_t k = first; k < t.keyframes.size(); ++k) {
      if (global[k] >= 0) continue;
      Keyframe kf = t.keyframes[k];
      kf.T_world = T_global_local * kf.T_world;
      kf.travelled += travel_offset;
      kf.scan += scan_offset;
      kf.drive = drive;
      global[k] = static_cast<int>(keyframes.size());
      keyframes.push_back(std::move(kf));
      out.keyframe_map_clouds.append(t.part.keyframe_map_clouds, k);
    }
    for (const KeyframeEdge& e : t.edges)
      if (e.kf_a >= first) edges.push_back({global[e.kf_a], global[e.kf_b], e.T_a_b, e.information});
    for (const auto& [scan, a] : t.attached)
      if (scan > t.keyframes[first].scan && scan <= t.count.last)
        attached[scan_offset + scan] = {global[a.keyframe], a.T_kf_scan};
    shared = t.ended ? global.back() : -1;
    own_from = t.count.last + 1;
    t.part = MappingResult();  // its clouds are the map's now
  }
}

MappingResult mapTracks(std::vector<ChunkTrack>& tracks, MappingResult out, const MappingConfig& config,
                        const std::vector<TimedFix>& fixes, const std::string& input) {
  Mapper mapper(config, out, fixes);
  int readable = 0;
  std::string first_error;
  for (const ChunkTrack& t : tracks) {
    readable += t.count.readable;
    if (first_error.empty()) first_error = t.count.first_error;
  }
  out.chunks = static_cast<int>(tracks.size());
  if (readable == 0)
    throw std::runtime_error("none of the " + std::to_string(out.scans.size()) + " scans in " + input +
                             " could be read (the first: " + first_error + ")");
  std::vector<Keyframe> keyframes;
  std::vector<KeyframeEdge> edges;
  std::map<int, ScanAttachment> attached;
  joinChunks(tracks, out, keyframes, edges, attached);
  mapper.adopt(std::move(keyframes), std::move(edges), std::move(attached));
  mapper.finish();
  return out;
}

namespace {

constexpr double kPlacementTranslationInformation = 1e-4;  // 1 / (100 m)^2
constexpr double kPlacementRotationInformation = 1e-2;     // 1 / (10 rad)^2

// Drive d's keyframes [k0, end) onto its GNSS fixes: the rigid transform from its frame to ENU.
Eigen::Isometry3d placeOnFixes(const std::vector<Keyframe>& keyframes, size_t k0, int d, const MappingResult& out,
                               const MappingConfig& config, const std::vector<TimedFix>& fixes) {
  std::vector<double> times;
  for (size_t k = k0; k < keyframes.size(); ++k) times.push_back(out.scans[keyframes[k].scan].time);
  const FixMatches matches = matchFixes(fixes, times, config.gnss.max_gap, std::vector<int>(times.size(), d));
  const Eigen::Vector3d lever(config.gnss.lever_x, config.gnss.lever_y, config.gnss.lever_z);
  std::vector<Eigen::Vector3d> antenna;
  for (const GnssFix& f : matches.fixes) antenna.push_back(keyframes[k0 + f.node].T_world * lever);
  if (antenna.size() < 3)
    throw std::runtime_error("drive " + std::to_string(d + 1) + " (" + out.drives[d].input + ") has " +
                             std::to_string(antenna.size()) +
                             " GNSS fixes matched to its keyframes: at least 3 place it beside the other drives "
                             "(map-chunk --gnss), or give it a --transform without GNSS");
  return alignToFixes(antenna, matches.fixes);
}

}  // namespace

MappingResult mapDrives(std::vector<std::vector<ChunkTrack>>& drives, const std::vector<DrivePlacement>& placements,
                        MappingResult out, const MappingConfig& config, const std::vector<TimedFix>& fixes) {
  Mapper mapper(config, out, fixes);
  std::vector<Keyframe> keyframes;
  std::vector<KeyframeEdge> edges;
  std::map<int, ScanAttachment> attached;
  out.chunks = 0;
  for (size_t d = 0; d < drives.size(); ++d) {
    DriveSpan& span = out.drives[d];
    int readable = 0;
    std::string first_error;
    for (const ChunkTrack& t : drives[d]) {
      readable += t.count.readable;
      if (first_error.empty()) first_error = t.count.first_error;
    }
    if (readable == 0)
      throw std::runtime_error("none of the " + std::to_string(span.scans) + " scans of drive " +
                               std::to_string(d + 1) + " (" + span.input +
                               ") could be read (the first: " + first_error + ")");
    out.chunks += static_cast<int>(drives[d].size());
    const size_t k0 = keyframes.size();
    joinChunks(drives[d], out, keyframes, edges, attached, span.first_scan, static_cast<int>(d));
    span.keyframes = static_cast<int>(keyframes.size() - k0);
    span.placed_by = placements[d].given ? "transform" : "gnss";
    const Eigen::Isometry3d T = placements[d].given
                                    ? placements[d].T_world_drive
                                    : placeOnFixes(keyframes, k0, static_cast<int>(d), out, config, fixes);
    for (size_t k = k0; k < keyframes.size(); ++k) keyframes[k].T_world = T * keyframes[k].T_world;
    // Until a loop joins them, only this edge ties the drive to the first: as weak as a gauge (the
    // graph stays connected for the solves between loops), so loops and fixes decide.
    if (d > 0) {
      Matrix6d weak = Matrix6d::Identity();
      weak.topLeftCorner<3, 3>() *= kPlacementTranslationInformation;
      weak.bottomRightCorner<3, 3>() *= kPlacementRotationInformation;
      edges.push_back({0, static_cast<int>(k0), keyframes[0].T_world.inverse() * keyframes[k0].T_world, weak});
    }
  }
  mapper.adopt(std::move(keyframes), std::move(edges), std::move(attached));
  mapper.finish();
  const auto drive_of = [&](int scan) {
    int d = 0;
    while (d + 1 < static_cast<int>(out.drives.size()) && scan >= out.drives[d + 1].first_scan) ++d;
    return d;
  };
  for (const LoopAttempt& a : out.loops)
    if (a.accepted && drive_of(a.query_scan) != drive_of(a.candidate_scan))
      ++out.drives[drive_of(a.query_scan)].loops_to_others, ++out.drives[drive_of(a.candidate_scan)].loops_to_others;
  for (size_t d = 0; d < out.drives.size(); ++d)
    if (out.drives[d].loops_to_others == 0)
      out.warnings.push_back("drive " + std::to_string(d + 1) + " (" + out.drives[d].input +
                             ") shares no loop with the other drives: it is placed by its " +
                             (out.drives[d].placed_by == "gnss" ? "GNSS fixes" : "--transform") + " alone");
  return out;
}

}  // namespace detail

std::vector<std::pair<int, int>> chunkRanges(int n, const ScaleConfig& scale) {
  if (scale.chunk_scans <= 0)
    throw std::invalid_argument("scale.chunk_scans is 0: the sequence is not cut into chunks");
  std::vector<std::pair<int, int>> ranges;
  for (const Chunk& c : cutChunks(n, scale)) ranges.emplace_back(c.own, c.end);
  return ranges;
}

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
  const int n = static_cast<int>(out.scans.size());
  std::vector<Chunk> chunks = config.scale.chunk_scans > 0 ? cutChunks(n, config.scale) : std::vector<Chunk>{};
  if (chunks.size() > 1 && !source.randomAccess()) {
    out.warnings.push_back("scale.chunk_scans is not used: the scans of " + source.description() +
                           " are read in order, one pass");
    chunks.clear();
  }
  std::mutex progress_mutex;
  int done = 0;
  const auto scan_done = [&]() {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress(++done, n);
  };
  if (chunks.size() <= 1) {
    Mapper mapper(config, out, fixes);
    const ReadCount count = trackScans(
        source, config, mapper, out, 0, false, [](int) { return true; }, scan_done);
    if (count.readable == 0)
      throw std::runtime_error("none of the " + std::to_string(n) + " scans in " + source.description() +
                               " could be read (the first: " + count.first_error + ")");
    mapper.finish();
    return out;
  }
  // Chunks are tracked on `workers` threads, each chunk by one, in any order; joined in order.
  std::vector<ChunkTrack> tracks(chunks.size());
  std::vector<std::exception_ptr> errors(chunks.size());
  std::atomic<size_t> next{0};
  const int workers = std::min<int>(static_cast<int>(chunks.size()),
                                    config.scale.workers > 0 ? config.scale.workers : availableCores());
  Stopwatch watch;
  {
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w)
      pool.emplace_back([&]() {
        for (size_t j = next++; j < chunks.size(); j = next++) {
          try {
            tracks[j] = detail::trackChunk(source, config, chunks[j], scan_done);
          } catch (...) {
            errors[j] = std::current_exception();
          }
        }
      });
    for (std::thread& t : pool) t.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
  out.stage_seconds["chunked odometry (wall)"] = watch.elapsed();
  out.chunk_workers = workers;
  return detail::mapTracks(tracks, std::move(out), config, fixes, source.description());
}

}  // namespace barymap::frontend
