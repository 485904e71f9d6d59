// Front end: the whole `barymap map` run, composed of its parts: scans are prepared (preprocess.hpp)
// one ahead on a second thread, tracked by the odometry (odometry.hpp), made keyframes
// (keyframe_graph.hpp), searched for loops (loop_closure.hpp); the keyframe graph is solved by the
// back end after each accepted loop and at the end (with GNSS fixes matched by time,
// gnss_matching.hpp); every scan then gets its pose. With scale.chunk_scans the odometry of
// chunks of the sequence runs on several threads first, each chunk from its own frame; the chunks
// are joined at the keyframe each shares with the next, and the loops are then searched in
// keyframe order as the one-pass run searches them.
#pragma once

#include <barymap/backend/solve.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/gnss_matching.hpp>
#include <barymap/frontend/keyframe_clouds.hpp>
#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/odometry.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace barymap::frontend {

// One recording of a merge of several (barymap merge): where its scans are in the result.
struct DriveSpan {
  std::string input;  // the scans it was made from (a fragment's input)
  int first_scan = 0, scans = 0;
  int keyframes = 0;
  std::string placed_by;    // "gnss" or "transform": how it was put beside the others
  int loops_to_others = 0;  // accepted loops to keyframes of other drives
};

struct MappingResult {
  std::vector<ScanFile> scans;                  // every input scan, in order
  std::vector<Eigen::Isometry3d> T_world_scan;  // one per input scan, world = first scan's frame
  std::vector<bool> skipped;                    // unreadable scans (their pose is interpolated)
  std::vector<std::string> skip_reasons;
  std::vector<std::pair<std::string, std::string>> skipped_entries;  // folder entries with a scan's
                                                                     // name that are no file (looping, dangling links)
  std::vector<bool> degraded;                                        // registration gated or failed: motion guess used
  std::vector<OdometryStep> registrations;                           // per scan: how its pose was decided, fitness
  std::vector<int> keyframe_scans;                                   // scan index of each keyframe
  PoseGraph graph;                                                   // vertex ids = keyframe scan indices
  std::vector<LoopAttempt> loops;
  KeyframeClouds keyframe_map_clouds;  // map-resolution clouds, keyframe frame
  SolveOptions solve_options;          // of the back-end solves
  SolveResult last_solve;
  int solves = 0;
  int chunks = 1, chunk_workers = 1;                // scale.chunk_scans: chunks tracked, threads
  int deskewed_scans = 0;                           // scans with per-point time, deskewed
  int gnss_matched = 0, gnss_unmatched = 0;         // fixes matched to a keyframe / not
  std::vector<std::string> gnss_unmatched_reasons;  // "line N: ..." for each unmatched fix
  std::vector<std::string> outlier_loop_reasons;    // "scan a - scan b: reason", per loop the last
                                                    // solve left out as an outlier
  bool gnss_used = false;                           // the outputs are in ENU
  std::vector<DriveSpan> drives;                    // a merge of several drives (else empty)
  std::map<std::string, double> stage_seconds;
  std::vector<std::string> warnings;
};

// progress(done, total) after each scan.
using Progress = std::function<void(int, int)>;

// Runs the pipeline; throws std::runtime_error when no scan is readable. With fixes, the final
// solve is the GNSS fusion and every output is in their ENU frame (else the first scan's frame).
MappingResult runMapping(const ScanSource& source, const MappingConfig& config, const Progress& progress = {},
                         const std::vector<TimedFix>& fixes = {});
// The scans of a folder (FolderScanSource with input.bin_fields).
MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config, const Progress& progress = {},
                         const std::vector<TimedFix>& fixes = {});

}  // namespace barymap::frontend
