// Front end (internal): one pass of the mapping pipeline. The mapper takes prepared scans in
// order, tracks them (odometry.hpp), makes keyframes, searches each keyframe's loops beside the
// tracking of the scans after it (loop_closure.hpp) and solves the keyframe graph after each
// accepted loop and at the end. Chunked runs and merges (chunks.hpp) hand it keyframes tracked
// elsewhere instead (adopt).
#pragma once

#include <barymap/backend/optimize.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/mapping.hpp>
#include <barymap/frontend/odometry.hpp>
#include <barymap/frontend/preprocess.hpp>

#include "chunks.hpp"
#include "parallel.hpp"
#include "spill_file.hpp"

#include <functional>
#include <map>
#include <memory>
#include <vector>

namespace barymap::frontend::detail {

using namespace barymap::backend;

// The threads the front end uses: scale.workers, or barymap::backend::maxThreads() (the available cores).
int frontendThreads(const ScaleConfig& scale);

// The state of one run: the keyframes and their edges, and the parts that add to them. It fills
// `out`, whose scans (records) are given; `threads` registrations and loop searches run at once
// (1: everything on the calling thread but the scan read ahead; the result is the same).
class Mapper {
 public:
  Mapper(const MappingConfig& config, MappingResult& out, const std::vector<TimedFix>& fixes, int threads);

  Vector6d velocity() const { return odometry_.velocity(); }
  void skip(int index, const std::string& why);

  // The first scan added at or after each of these indices becomes a keyframe (a chunk's ends).
  void forceKeyframes(std::vector<int> from) { force_from_ = std::move(from); }
  bool forcedAll() const { return force_from_.empty(); }

  // Scan `index` of out.scans, read and prepared: tracked, made a keyframe or attached to one.
  void addScan(int index, const PreparedScan& scan);

  const std::vector<Keyframe>& keyframes();
  const std::vector<KeyframeEdge>& odometryEdges() const { return odometry_edges_; }
  const std::map<int, ScanAttachment>& attached() const { return attached_; }
  // The loops accepted so far (keyframe indices), the search under way settled.
  const std::vector<KeyframeEdge>& loops() {
    settleLoopSearch();
    return loops_.loops();
  }

  // Keyframes tracked elsewhere (chunks, joined) with the loops their chunks found: the loops
  // between chunks are searched in keyframe order, as the sequential run searches them while
  // tracking, each accepted one followed by a solve.
  void adopt(JoinedTracks joined);

  // Loop candidates verified by `verifier` (a merge's, on other machines) instead of the threads.
  void setLoopVerifier(LoopVerifier verifier) { loops_.setVerifier(std::move(verifier)); }

  // Adds the odometry's and the loop search's stage times to `out`.
  void addStageSeconds(MappingResult& out) const;

  // The loops searched again from the solved poses (loop_closure.recheck_after_optimise), each
  // pass that accepts one followed by a solve.
  void recheckLoops();
  // The rechecks of the loops with the drift closed, the final solve (GNSS fusion with fixes),
  // every scan's pose and the solved graph into the result.
  void finish();

 private:
  std::vector<int> loopQueries() const;
  void addKeyframe(int scan, const OdometryStep& step, const PreparedScan& prepared);
  void launchLoopSearch(int k);
  Eigen::Isometry3d settleLoopSearch();
  void spillBehindSubmap();
  Eigen::Isometry3d optimise(bool final_solve);
  std::vector<GnssFix> matchedFixes(const OptimizeOptions& options);

  const MappingConfig& c_;
  MappingResult& out_;
  const std::vector<TimedFix>& fixes_;
  int threads_;
  Odometry odometry_;
  LoopCloser loops_;
  std::vector<Keyframe> keyframes_;
  std::vector<KeyframeEdge> odometry_edges_;
  std::map<int, ScanAttachment> attached_;  // scans that are not keyframes
  std::vector<int> force_from_;
  int last_registered_ = -1;          // the last scan odometry registered (not degraded)
  OutlierReport last_outliers_;       // of the last solve, over the keyframe graph's edges
  std::vector<GnssFix> final_fixes_;  // the fixes the final solve used (node: keyframe index)
  std::shared_ptr<SpillFile> registration_spill_;
  size_t spilled_upto_ = 0;      // keyframes before it have their registration cloud spilled
  Beside<bool> pending_search_;  // last: destroyed (waited for) before what it reads
};

// Reads, prepares (one scan ahead, beside the tracking) and tracks scans from `begin` until the
// end or until the mapper has made every keyframe it was told to force. `counted(i)`: scan i is
// this run's own (progress, counts); the others are a chunk's warm-up.
ReadCount trackScans(const ScanSource& source, const MappingConfig& config, Mapper& mapper, MappingResult& out,
                     int begin, bool stop_when_forced, const std::function<bool(int)>& counted,
                     const std::function<void()>& scan_done);

}  // namespace barymap::frontend::detail
