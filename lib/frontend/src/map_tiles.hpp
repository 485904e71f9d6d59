// Front end (internal): the pieces of the map's assembly by tiles that this process's threads
// (map_assembly.cpp) and other machines (map_tasks.cpp, barymap assemble) share, so that a tile
// gives the same voxels wherever it is assembled.
#pragma once

#include <barymap/frontend/map_export.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/io/point_cloud_io.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

namespace barymap::frontend {
class SpillFile;
}

namespace barymap::frontend::detail {

// A voxel as a tile's run stores it: its key (which orders it), then its centroid.
struct StoredVoxel {
  std::uint64_t key;
  io::PointXYZI point;
};
static_assert(sizeof(StoredVoxel) == 24, "StoredVoxel must be packed");

// The voxel columns a keyframe's points fall in, inclusive; `any` is false for an empty cloud.
struct Footprint {
  bool any = false;
  std::int64_t lo_x = 0, lo_y = 0, hi_x = 0, hi_y = 0;
  bool meets(const VoxelAccumulator::Columns& c) const {
    return any && hi_x >= c.lo_x && lo_x < c.hi_x && hi_y >= c.lo_y && lo_y < c.hi_y;
  }
};
Footprint footprint(const Cloud& cloud, const Eigen::Isometry3d& T, double leaf);

// A tile: its voxel columns and the keyframes whose footprint meets them, in order.
struct Tile {
  VoxelAccumulator::Columns columns;
  std::vector<size_t> keyframes;
};
// The square tiles of `side` columns the footprints reach, in key order.
std::vector<Tile> planTiles(const std::vector<Footprint>& footprints, std::int64_t side);
// What the writers need to know of the points before they read them.
struct Extent {
  std::uint64_t points = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  float max_intensity = 0.0f;
  void add(const io::PointXYZI& p);
  void add(const Extent& e);
};

// Keyframe k's cloud (in memory, or read into `scratch`) and its pose.
using TileCloud = std::function<const Cloud&(size_t k, Cloud& scratch)>;
using TilePose = std::function<const Eigen::Isometry3d&(size_t k)>;

struct TileRun;
// Where an assembled tile's sorted voxels go (called under a lock, one tile at a time): fills
// `run`'s file, offset and voxels. `alone`: the map is this one tile (it may stay in memory).
using TileSink = std::function<void(std::vector<StoredVoxel>& voxels, TileRun& run, bool alone)>;
// Assembles `tiles` on up to `threads` threads; a tile whose grid outgrows `max_bytes` is
// assembled again in quarters, in a later pass. Every attempt, in order, as a run.
std::vector<TileRun> assembleTiles(std::vector<Tile> tiles, const std::vector<Footprint>& footprints,
                                   const TileCloud& cloud, const TilePose& pose, double leaf, size_t max_bytes,
                                   int threads, const TileSink& sink);

// One attempt at a tile, made here or by another machine: its run of voxels in the file that machine
// wrote (none when `assembled` is false: the tile was assembled again in quarters), the run's
// extent and the attempt's seconds.
struct TileRun {
  std::shared_ptr<const SpillFile> file;
  std::uint64_t offset = 0, voxels = 0;
  bool assembled = true;
  Extent extent;
  double seconds = 0;
};
// `tiles` handed out as files (MapTaskFiles) and waited for; std::runtime_error when a part does
// not come within the timeout.
std::vector<TileRun> assembleTilesByFiles(const std::vector<Tile>& tiles, const std::vector<Footprint>& footprints,
                                          const MappingResult& result, const MapConfig& config,
                                          const MapTaskFiles& tasks);

}  // namespace barymap::frontend::detail
