// Front end: what a mapping run leaves behind: the merged map and its files (report.hpp: the
// report).
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/point_cloud_io.hpp>

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace barymap::frontend {

class SpillFile;
namespace detail {
struct TileRun;
}
struct MapTaskFiles;

// The merged map: keyframe clouds in the world frame by their optimised poses, voxel filtered
// (map.voxel_size), as the writers read it: centroids in voxel order (z, then y, then x). Built
// tile by tile (map.tile_size, square columns of the grid) and, with more than one tile, kept in a
// temporary file, so that memory follows the tile, not the map. The same points in the same
// order whatever the tiles: a voxel lies in one tile, where its points are summed in keyframe
// order as one grid over the whole map sums them.
class AssembledMap {
 public:
  std::uint64_t size() const { return size_; }
  int tiles() const { return tiles_; }
  // Of the points; zero for an empty map.
  const Eigen::Vector3d& lo() const { return lo_; }
  const Eigen::Vector3d& hi() const { return hi_; }
  float maxIntensity() const { return max_intensity_; }
  // The points in blocks, in order, from the first each time.
  void forEachBlock(const io::PointBlock& block) const;
  // All of them in memory (for small maps and tests).
  Cloud::Ptr cloud() const;
  // The seconds each tile's grid took, one entry per attempt (a tile assembled again in
  // quarters counts its first attempt too): the independent tasks of the assembly.
  const std::vector<double>& tileSeconds() const { return tile_seconds_; }

 private:
  friend AssembledMap assembleMap(const MappingResult&, const MapConfig&, int, const MapTaskFiles*);
  struct Run {
    std::shared_ptr<const SpillFile> file;  // where the run lies
    std::uint64_t offset = 0, voxels = 0;
  };
  std::vector<io::PointXYZI> points_;  // one tile: the points themselves
  std::vector<Run> runs_;              // more: each tile's sorted voxels, a run of them
  std::vector<double> tile_seconds_;
  std::uint64_t size_ = 0;
  int tiles_ = 0;
  Eigen::Vector3d lo_ = Eigen::Vector3d::Zero(), hi_ = Eigen::Vector3d::Zero();
  float max_intensity_ = 0.0f;
};

// Where the tiles are handed to other machines (barymap-dask): DIR/tiles.jobs, in `parts` parts
// (tiles i, i + P, ...) that `barymap assemble` writes into DIR, waited for up to
// `timeout_seconds`. The same points as assembled here.
struct MapTaskFiles {
  std::string dir;
  int parts = 1;
  double timeout_seconds = 3600;
};

// Tiles are assembled on up to `threads` threads at once (0: the cores), or with `tasks` by
// others (a map in one piece, map.tile_size 0, is always assembled here).
AssembledMap assembleMap(const MappingResult& result, const MapConfig& map, int threads = 1,
                         const MapTaskFiles* tasks = nullptr);

// Assembles part `part` of the tiles of DIR/tiles.jobs (`jobs_path`) on up to `threads` threads
// into that part's files in DIR, each written whole or not at all (barymap assemble).
void assembleTilesPart(const std::string& jobs_path, int part, int threads);

// What writeMappingOutputs wrote, for the report.
struct MapOutputs {
  std::vector<std::string> files;
  double las_intensity_scale = 0.0;  // LAS intensity = map intensity * this (0: no LAS)
  std::string las_crs;               // "EPSG:326zz" / "EPSG:327zz", or "local"
};

// Writes OUT_DIR/{map.pcd|ply|las (map.format), poses_kitti.txt, trajectory_tum.txt, graph.g2o,
// preview.png}, each completely or not at all. With `georef` (a georeferenced run) map.las is in
// UTM (the origin's zone) with its CRS; `utm_trajectory` adds trajectory_utm.csv.
MapOutputs writeMappingOutputs(const std::string& out_dir, const MappingResult& result, const AssembledMap& map,
                               const MappingConfig& config, const io::Georeference* georef = nullptr,
                               bool utm_trajectory = false);

// LAS intensities are 16-bit, normalised to the sensor's range (LAS 1.4, 2.6): the range is
// judged from the largest value, `top`: 1 (reflectivity 0-1), 255 (8-bit) or 65535; beyond, the largest.
double lasIntensityScale(float top);

}  // namespace barymap::frontend
