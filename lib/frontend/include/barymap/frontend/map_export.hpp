// Front end: what a mapping run leaves behind: the merged map, the files, the report.
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/io/json.hpp>

#include <string>

namespace barymap::frontend {

// The merged map: keyframe clouds in the world frame by their optimised poses, voxel filtered.
Cloud::Ptr assembleMap(const MappingResult& result, double voxel_size);

// Writes OUT_DIR/{map.pcd, poses_kitti.txt, trajectory_tum.txt, graph.g2o, preview.png}, each
// completely or not at all.
void writeMappingOutputs(const std::string& out_dir, const MappingResult& result, const Cloud& map,
                         const MappingConfig& config);

// The report of a run: scans, skipped files (with the reason), keyframes, interpolated and
// degraded scans, loop candidates tried/accepted/rejected with fitness, back-end solves and the
// last solve, per-stage seconds.
io::Json mappingReport(const MappingResult& result);

}  // namespace barymap::frontend
