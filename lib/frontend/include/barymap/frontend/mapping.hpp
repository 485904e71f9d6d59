// Front end: the whole `barymap map` run. Scans -> preprocessing -> registration against a
// keyframe submap -> keyframes -> proximity loop candidates -> verification -> back-end solve
// (searching again after each) -> per-scan poses -> merged map.
#pragma once

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace barymap::frontend {

struct LoopAttempt {
  int query_scan = 0;
  int candidate_scan = 0;
  double distance = 0.0;      // metres between the estimates when tried
  double fitness = 0.0;
  double inlier_ratio = 0.0;
  double offset = 0.0;        // |t| of the registered loop transform
  bool accepted = false;
  std::string reason;         // why rejected
};

struct MappingResult {
  std::vector<ScanFile> scans;                   // every input scan, in order
  std::vector<Eigen::Isometry3d> T_world_scan;   // one per input scan, world = first scan's frame
  std::vector<bool> skipped;                     // unreadable scans (their pose is interpolated)
  std::vector<std::string> skip_reasons;
  std::vector<bool> degraded;                    // registration gated or failed: motion guess used
  std::vector<int> keyframe_scans;               // scan index of each keyframe
  PoseGraph graph;                               // vertex ids = keyframe scan indices
  std::vector<LoopAttempt> loops;
  std::vector<Cloud::Ptr> keyframe_map_clouds;   // map-resolution clouds, keyframe frame
  SolveResult last_solve;
  int solves = 0;
  int gnss_matched = 0, gnss_unmatched = 0;       // fixes matched to a keyframe / not
  std::vector<std::string> gnss_unmatched_reasons;  // "line N: ..." for each unmatched fix
  std::vector<std::string> outlier_loop_reasons;    // "scan a - scan b: reason", per loop the last
                                                    // solve left out as an outlier
  bool gnss_used = false;                         // the outputs are in ENU
  std::map<std::string, double> stage_seconds;
  std::vector<std::string> warnings;
};

// progress(done, total) after each scan.
using Progress = std::function<void(int, int)>;

// GNSS fixes for the final solve, already in ENU, stamped with their time.
struct TimedFix {
  double time = 0.0;
  int line = 0;  // in the GNSS file, for the report
  GnssFix fix;  // fix.node is ignored: the matching keyframe is found by time
};

// Runs the pipeline; throws std::runtime_error when no scan is readable. With fixes, the final
// solve is the GNSS fusion and every output is in their ENU frame (else the first scan's frame).
MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config,
                         const Progress& progress = {}, const std::vector<TimedFix>& fixes = {});

// The merged map: keyframe clouds in the world frame by their optimised poses, voxel filtered.
Cloud::Ptr assembleMap(const MappingResult& result, double voxel_size);

// Writes OUT_DIR/{map.pcd, poses_kitti.txt, trajectory_tum.txt, graph.g2o, preview.png}, each
// completely or not at all.
void writeMappingOutputs(const std::string& out_dir, const MappingResult& result, const Cloud& map,
                         const MappingConfig& config);

}  // namespace barymap::frontend

#include <barymap/io/json.hpp>

namespace barymap::frontend {
// The report of a run: scans, skipped files (with the reason), keyframes, interpolated and
// degraded scans, loop candidates tried/accepted/rejected with fitness, back-end solves and the
// last solve, per-stage seconds.
io::Json mappingReport(const MappingResult& result);
}  // namespace barymap::frontend
