// Front end: what a mapping run leaves behind: the merged map and its files (report.hpp: the
// report).
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>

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

}  // namespace barymap::frontend
