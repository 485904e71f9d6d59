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

// What the run decided for one input scan.
struct ScanRecord {
  ScanFile file;                                              // path, name, time
  OdometryStep step;                                          // how the odometry placed it (step.degraded:
                                                              // by the motion prior), fitness, starts
  Eigen::Isometry3d T_world = Eigen::Isometry3d::Identity();  // its optimised pose
  bool skipped = false;                                       // unreadable: its pose is interpolated
  std::string skip_reason;
  int keyframe = -1;  // its keyframe's index, when it is one

  // Registered, but not to be trusted as it is: degraded, or degenerate along a direction.
  bool weak() const { return !skipped && (step.degraded || step.degenerate); }
};

struct MappingResult {
  std::vector<ScanRecord> scans;                                     // every input scan, in order
  std::vector<std::pair<std::string, std::string>> skipped_entries;  // folder entries with a scan's
                                                                     // name that are no file (looping,
                                                                     // dangling links)
  std::vector<int> keyframe_scans;                                   // scan index of each keyframe
  backend::PoseGraph graph;                                          // vertex ids = keyframe scan indices
  std::vector<LoopAttempt> loops;
  KeyframeClouds keyframe_map_clouds;   // map-resolution clouds, keyframe frame
  backend::SolveOptions solve_options;  // of the back-end solves
  backend::SolveResult last_solve;
  int solves = 0;
  int chunks = 1, chunk_workers = 1;                // scale.chunk_scans: chunks tracked, threads
  int deskewed_scans = 0;                           // scans with per-point time, deskewed
  int gnss_matched = 0, gnss_unmatched = 0;         // fixes matched to a keyframe / not
  std::vector<std::string> gnss_unmatched_reasons;  // "line N: ..." for each unmatched fix
  std::vector<std::string> outlier_loop_reasons;    // "scan a - scan b: reason", per loop the last
                                                    // solve left out as an outlier
  bool gnss_used = false;                           // the outputs are in ENU
  // With GNSS: each fix the final solve used, at its keyframe's scan, and how far the antenna's
  // solved position is from it (metres, 3D; horizontal only for a fix without altitude).
  struct FixResidual {
    int scan = 0;
    Eigen::Vector3d enu = Eigen::Vector3d::Zero();
    double residual = 0.0;
  };
  std::vector<FixResidual> gnss_residuals;
  // A chunked run or a merge: the scans each chunk (or fragment) contributed and where it was
  // joined to the one before (-1 for a drive's first).
  struct ChunkSpan {
    std::string source;  // "chunk N" or the fragment's folder
    int first_scan = 0, last_scan = 0, joined_at = -1;
  };
  std::vector<ChunkSpan> chunk_spans;
  std::vector<DriveSpan> drives;  // a merge of several drives (else empty)
  std::map<std::string, double> stage_seconds;
  std::vector<std::string> warnings;

  // The optimised poses, one per input scan (world = the first scan's frame, or ENU).
  std::vector<Eigen::Isometry3d> poses() const;
  int skippedScans() const;
};

// Records for `files`, nothing decided yet.
std::vector<ScanRecord> scanRecords(const std::vector<ScanFile>& files);

// progress(done, total) after each scan.
using Progress = std::function<void(int, int)>;

// Runs the pipeline; throws std::runtime_error when no scan is readable. With fixes, the final
// solve is the GNSS fusion and every output is in their ENU frame (else the first scan's frame).
MappingResult runMapping(const ScanSource& source, const MappingConfig& config, const Progress& progress = {},
                         const std::vector<TimedFix>& fixes = {});
// The scans of a folder (FolderScanSource with input.bin_fields).
MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config, const Progress& progress = {},
                         const std::vector<TimedFix>& fixes = {});

// The scan ranges [own, end) a chunked run (scale.chunk_scans > 0) cuts `n` scans into: chunks
// of chunk_scans, a short remainder (under half a chunk) joined to the last. The fragments of
// these ranges (fragment.hpp) merge to that run's result.
std::vector<std::pair<int, int>> chunkRanges(int n, const ScaleConfig& scale);

}  // namespace barymap::frontend
