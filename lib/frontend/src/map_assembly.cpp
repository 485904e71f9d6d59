// Front end: the merged map, assembled tile by tile (see map_export.hpp).
#include <barymap/frontend/map_export.hpp>
#include <barymap/frontend/preprocess.hpp>

#include <barymap/backend/cores.hpp>

#include "parallel.hpp"
#include "spill_file.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <queue>
#include <utility>

namespace barymap::frontend {

namespace {

// A voxel as a tile's run stores it: its key (which orders it), then its centroid.
struct StoredVoxel {
  std::uint64_t key;
  io::PointXYZI point;
};
static_assert(sizeof(StoredVoxel) == 24, "StoredVoxel must be packed");

constexpr size_t kBlockPoints = 4096;  // points handed to the writers at a time, read from a run at a time

std::int64_t floorDiv(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// The voxel columns a keyframe's points fall in, inclusive; `any` is false for an empty cloud.
struct Footprint {
  bool any = false;
  std::int64_t lo_x = 0, lo_y = 0, hi_x = 0, hi_y = 0;
};

Footprint footprint(const Cloud& cloud, const Eigen::Isometry3d& T, double leaf) {
  // The same voxel indices as VoxelAccumulator::add computes.
  const double inv = 1.0 / leaf;
  Footprint f;
  f.lo_x = f.lo_y = std::numeric_limits<std::int64_t>::max();
  f.hi_x = f.hi_y = std::numeric_limits<std::int64_t>::min();
  for (const PointT& p : cloud) {
    const Eigen::Vector3d q = T * p.getVector3fMap().cast<double>();
    if (!q.allFinite()) continue;
    const Eigen::Vector3d v = (q * inv).array().floor();
    const auto x = static_cast<std::int64_t>(v.x()), y = static_cast<std::int64_t>(v.y());
    f.any = true;
    f.lo_x = std::min(f.lo_x, x), f.hi_x = std::max(f.hi_x, x);
    f.lo_y = std::min(f.lo_y, y), f.hi_y = std::max(f.hi_y, y);
  }
  return f;
}

// What the writers need to know of the points before they read them.
struct Extent {
  std::uint64_t points = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  float max_intensity = 0.0f;
  void add(const io::PointXYZI& p) {
    ++points;
    const Eigen::Vector3d q(p.x, p.y, p.z);
    lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
    if (std::isfinite(p.intensity)) max_intensity = std::max(max_intensity, p.intensity);
  }
  void add(const Extent& e) {
    points += e.points;
    lo = lo.cwiseMin(e.lo), hi = hi.cwiseMax(e.hi);
    max_intensity = std::max(max_intensity, e.max_intensity);
  }
};

io::PointXYZI packed(const PointT& p) { return {p.x, p.y, p.z, p.intensity}; }

}  // namespace

AssembledMap assembleMap(const MappingResult& result, const MapConfig& config, int threads) {
  if (threads <= 0) threads = backend::maxThreads();
  const size_t n = result.keyframe_scans.size();
  const auto pose = [&](size_t k) -> const Eigen::Isometry3d& {
    return result.scans[static_cast<size_t>(result.keyframe_scans[k])].T_world;
  };
  const double leaf = config.voxel_size;
  const std::int64_t side = config.tile_size > 0 ? std::max<std::int64_t>(1, std::llround(config.tile_size / leaf)) : 0;

  // Which tiles each keyframe reaches, by one pass over its points: tile -> keyframes, in order.
  std::map<std::pair<std::int64_t, std::int64_t>, std::vector<size_t>> tiles;
  if (side > 0) {
    std::vector<Footprint> footprints(n);
    const size_t parts = static_cast<size_t>(std::max(1, threads));  // one cloud buffer each
    detail::parallelFor(parts, threads, [&](size_t part) {
      Cloud scratch;
      for (size_t k = part * n / parts; k < (part + 1) * n / parts; ++k)
        footprints[k] = footprint(result.keyframe_map_clouds.read(k, scratch), pose(k), leaf);
    });
    for (size_t k = 0; k < n; ++k) {
      const Footprint& f = footprints[k];
      if (!f.any) continue;
      for (std::int64_t tx = floorDiv(f.lo_x, side); tx <= floorDiv(f.hi_x, side); ++tx)
        for (std::int64_t ty = floorDiv(f.lo_y, side); ty <= floorDiv(f.hi_y, side); ++ty) tiles[{tx, ty}].push_back(k);
    }
  }

  AssembledMap map;
  Extent extent;
  if (tiles.size() <= 1) {
    // One grid over the whole map, held in memory.
    VoxelAccumulator grid(leaf);
    Cloud scratch;
    for (size_t k = 0; k < n; ++k) grid.add(result.keyframe_map_clouds.read(k, scratch), pose(k));
    map.points_.reserve(grid.voxels());
    grid.forEachVoxel([&](std::uint64_t, const PointT& p) {
      map.points_.push_back(packed(p));
      extent.add(map.points_.back());
    });
    map.tiles_ = 1;
  } else {
    // Tile by tile, each grid's sorted voxels a run in a temporary file; the runs merge by key.
    map.file_ = std::make_shared<SpillFile>("map.tile_size=0");
    std::vector<std::pair<std::pair<std::int64_t, std::int64_t>, std::vector<size_t>>> order(tiles.begin(),
                                                                                             tiles.end());
    tiles.clear();
    map.runs_.resize(order.size());
    std::vector<Extent> extents(order.size());
    std::mutex appending;
    detail::parallelFor(order.size(), threads, [&](size_t t) {
      const auto& [tile, keyframes] = order[t];
      const VoxelAccumulator::Columns columns{tile.first * side, tile.second * side, (tile.first + 1) * side,
                                              (tile.second + 1) * side};
      std::vector<StoredVoxel> voxels;
      {
        VoxelAccumulator grid(leaf);
        Cloud scratch;
        for (size_t k : keyframes) grid.add(result.keyframe_map_clouds.read(k, scratch), pose(k), &columns);
        voxels.reserve(grid.voxels());
        grid.forEachVoxel([&](std::uint64_t key, const PointT& p) {
          voxels.push_back({key, packed(p)});
          extents[t].add(voxels.back().point);
        });
      }
      const std::lock_guard<std::mutex> lock(appending);
      map.runs_[t] = {map.file_->append(voxels.data(), voxels.size() * sizeof(StoredVoxel)), voxels.size()};
    });
    for (const Extent& e : extents) extent.add(e);
    map.tiles_ = static_cast<int>(order.size());
  }
  map.size_ = extent.points;
  if (extent.points) map.lo_ = extent.lo, map.hi_ = extent.hi;
  map.max_intensity_ = extent.max_intensity;
  return map;
}

void AssembledMap::forEachBlock(const io::PointBlock& block) const {
  if (!file_) {
    for (size_t at = 0; at < points_.size(); at += kBlockPoints)
      block(points_.data() + at, std::min(kBlockPoints, points_.size() - at));
    return;
  }
  // A k-way merge of the runs by key, each read a block at a time.
  struct Cursor {
    std::vector<StoredVoxel> buffer;
    size_t next = 0;
    std::uint64_t read = 0;  // voxels of the run read so far
  };
  std::vector<Cursor> cursors(runs_.size());
  const auto refill = [&](size_t r) {
    Cursor& c = cursors[r];
    const std::uint64_t count = std::min<std::uint64_t>(kBlockPoints, runs_[r].voxels - c.read);
    c.buffer.resize(count);
    file_->read(c.buffer.data(), count * sizeof(StoredVoxel), runs_[r].offset + c.read * sizeof(StoredVoxel));
    c.read += count;
    c.next = 0;
    return count > 0;
  };
  using Head = std::pair<std::uint64_t, size_t>;  // key, run
  std::priority_queue<Head, std::vector<Head>, std::greater<Head>> heads;
  for (size_t r = 0; r < runs_.size(); ++r)
    if (refill(r)) heads.push({cursors[r].buffer[0].key, r});
  std::vector<io::PointXYZI> out;
  out.reserve(kBlockPoints);
  while (!heads.empty()) {
    const size_t r = heads.top().second;
    heads.pop();
    Cursor& c = cursors[r];
    out.push_back(c.buffer[c.next++].point);
    if (out.size() == kBlockPoints) block(out.data(), out.size()), out.clear();
    if (c.next < c.buffer.size() || refill(r)) heads.push({c.buffer[c.next].key, r});
  }
  if (!out.empty()) block(out.data(), out.size());
}

Cloud::Ptr AssembledMap::cloud() const {
  Cloud::Ptr out(new Cloud);
  out->reserve(size_);
  forEachBlock([&](const io::PointXYZI* p, size_t count) {
    for (const io::PointXYZI* end = p + count; p != end; ++p) out->push_back(PointT(p->x, p->y, p->z, p->intensity));
  });
  return out;
}

}  // namespace barymap::frontend
