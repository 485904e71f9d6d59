// Front end: what a mapping run leaves behind: the merged map, the files, the report.
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/json.hpp>

#include <string>
#include <vector>

namespace barymap::frontend {

// The merged map: keyframe clouds in the world frame by their optimised poses, voxel filtered.
Cloud::Ptr assembleMap(const MappingResult& result, double voxel_size);

// What writeMappingOutputs wrote, for the report.
struct MapOutputs {
  std::vector<std::string> files;
  double las_intensity_scale = 0.0;  // LAS intensity = map intensity * this (0: no LAS)
  std::string las_crs;               // "EPSG:326zz" / "EPSG:327zz", or "local"
};

// Writes OUT_DIR/{map.pcd|ply|las (map.format), poses_kitti.txt, trajectory_tum.txt, graph.g2o,
// preview.png}, each completely or not at all. With `georef` (a georeferenced run) map.las is in
// UTM (the origin's zone) with its CRS; `utm_trajectory` adds trajectory_utm.csv.
MapOutputs writeMappingOutputs(const std::string& out_dir, const MappingResult& result, const Cloud& map,
                               const MappingConfig& config, const io::Georeference* georef = nullptr,
                               bool utm_trajectory = false);

// LAS intensities are 16-bit, normalised to the sensor's range (LAS 1.4, 2.6): the range is
// judged from the largest value: 1 (reflectivity 0-1), 255 (8-bit) or 65535; beyond, the largest.
double lasIntensityScale(const Cloud& map);

// Whether a run can be trusted: degraded when more than `max_degraded_share` of the registered
// scans were degraded or degenerate (registration.max_degraded_share); those scans as ranges "a-b".
// Partial when part of the input was skipped (unreadable scans, scan-named entries that are not
// files): the map is built, but not from everything the user gave.
struct MappingStatus {
  bool degraded = false;
  bool partial = false;
  int skipped_inputs = 0;  // skipped scans and entries
  int degraded_scans = 0;  // degraded or degenerate, by cause (each scan counted once, first
                           // cause that applies):
  int unregistered = 0;    // degraded: no start registered consistently
  int ambiguous = 0;       // two places matched alike (OdometryStep::ambiguous)
  int speed_jumps = 0;     // a speed that jumped and jumped back (OdometryStep::speed_jump)
  int open_direction = 0;  // the geometry left a direction open (degenerate otherwise)
  double degraded_share = 0.0;
  std::vector<std::string> ranges;
};
MappingStatus mappingStatus(const MappingResult& result, double max_degraded_share);
// "degraded", "partial" or "ok", in that order of precedence.
const char* toString(const MappingStatus& status);

// The report of a run: its status, scans, skipped files (with the reason), keyframes,
// interpolated and degraded scans, per-scan registration (who decided the pose, fitness, inlier
// ratio, the prior's uncertainty, starts tried), loop candidates tried/accepted/rejected with
// fitness, back-end solves and the last solve, per-stage seconds.
io::Json mappingReport(const MappingResult& result, double max_degraded_share);

}  // namespace barymap::frontend
