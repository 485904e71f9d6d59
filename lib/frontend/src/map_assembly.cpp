// Front end: the merged map, assembled tile by tile (see map_export.hpp).
#include <barymap/frontend/map_export.hpp>
#include <barymap/frontend/preprocess.hpp>

#include <barymap/backend/cores.hpp>
#include <barymap/backend/timing.hpp>

#include "map_tiles.hpp"
#include "parallel.hpp"
#include "spill_file.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <queue>
#include <stdexcept>
#include <string>
#include <utility>

namespace barymap::frontend {

namespace detail {

namespace {
std::int64_t floorDiv(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
io::PointXYZI packed(const PointT& p) { return {p.x, p.y, p.z, p.intensity}; }
}  // namespace

Footprint footprint(const Cloud& cloud, const Eigen::Isometry3d& T, double leaf) {
  const double inv = 1.0 / leaf;
  Footprint f;
  f.lo_x = f.lo_y = std::numeric_limits<std::int64_t>::max();
  f.hi_x = f.hi_y = std::numeric_limits<std::int64_t>::min();
  for (const PointT& p : cloud) {
    const Eigen::Vector3d q = T * p.getVector3fMap().cast<double>();
    if (!q.allFinite()) continue;
    const Eigen::Vector3d v = VoxelAccumulator::voxelOf(q, inv);
    const auto x = static_cast<std::int64_t>(v.x()), y = static_cast<std::int64_t>(v.y());
    f.any = true;
    f.lo_x = std::min(f.lo_x, x), f.hi_x = std::max(f.hi_x, x);
    f.lo_y = std::min(f.lo_y, y), f.hi_y = std::max(f.hi_y, y);
  }
  return f;
}

std::vector<Tile> planTiles(const std::vector<Footprint>& footprints, std::int64_t side) {
  std::map<std::pair<std::int64_t, std::int64_t>, std::vector<size_t>> tiles;
  for (size_t k = 0; k < footprints.size(); ++k) {
    const Footprint& f = footprints[k];
    if (!f.any) continue;
    for (std::int64_t tx = floorDiv(f.lo_x, side); tx <= floorDiv(f.hi_x, side); ++tx)
      for (std::int64_t ty = floorDiv(f.lo_y, side); ty <= floorDiv(f.hi_y, side); ++ty) tiles[{tx, ty}].push_back(k);
  }
  std::vector<Tile> out;
  for (auto& [t, keyframes] : tiles)
    out.push_back(
        {{t.first * side, t.second * side, (t.first + 1) * side, (t.second + 1) * side}, std::move(keyframes)});
  return out;
}

namespace {

// The four quarters of a tile (two halves for a tile one column wide), each with the keyframes
// that reach it; none for a tile of one column.
std::vector<Tile> quarters(const Tile& tile, const std::vector<Footprint>& footprints) {
  const VoxelAccumulator::Columns& c = tile.columns;
  const std::int64_t mid_x = c.lo_x + (c.hi_x - c.lo_x) / 2, mid_y = c.lo_y + (c.hi_y - c.lo_y) / 2;
  std::vector<std::pair<std::int64_t, std::int64_t>> xs{{c.lo_x, mid_x}, {mid_x, c.hi_x}};
  std::vector<std::pair<std::int64_t, std::int64_t>> ys{{c.lo_y, mid_y}, {mid_y, c.hi_y}};
  if (mid_x == c.lo_x) xs = {{c.lo_x, c.hi_x}};
  if (mid_y == c.lo_y) ys = {{c.lo_y, c.hi_y}};
  std::vector<Tile> out;
  if (xs.size() * ys.size() == 1) return out;
  for (const auto& [lo_x, hi_x] : xs)
    for (const auto& [lo_y, hi_y] : ys) {
      Tile part{{lo_x, lo_y, hi_x, hi_y}, {}};
      for (size_t k : tile.keyframes)
        if (footprints[k].meets(part.columns)) part.keyframes.push_back(k);
      if (!part.keyframes.empty()) out.push_back(std::move(part));
    }
  return out;
}

}  // namespace

void Extent::add(const io::PointXYZI& p) {
  ++points;
  const Eigen::Vector3d q(p.x, p.y, p.z);
  lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  if (std::isfinite(p.intensity)) max_intensity = std::max(max_intensity, p.intensity);
}

void Extent::add(const Extent& e) {
  points += e.points;
  lo = lo.cwiseMin(e.lo), hi = hi.cwiseMax(e.hi);
  max_intensity = std::max(max_intensity, e.max_intensity);
}

namespace {

// The tile's voxels, sorted by key, and their extent; false, with nothing in `voxels`, when its
// grid would hold more than `max_bytes` (then it is assembled again in quarters).
bool tileVoxels(const Tile& tile, const TileCloud& cloud, const TilePose& pose, double leaf, size_t max_bytes,
                std::vector<StoredVoxel>& voxels, Extent& extent) {
  voxels.clear();
  VoxelAccumulator grid(leaf, max_bytes);
  Cloud scratch;
  for (size_t k : tile.keyframes) {
    grid.add(cloud(k, scratch), pose(k), &tile.columns);
    if (grid.full()) return false;
  }
  voxels.reserve(grid.voxels());
  grid.forEachVoxel([&](std::uint64_t key, const PointT& p) {
    voxels.push_back({key, packed(p)});
    extent.add(voxels.back().point);
  });
  return true;
}

}  // namespace

std::vector<TileRun> assembleTiles(std::vector<Tile> pending, const std::vector<Footprint>& footprints,
                                   const TileCloud& cloud, const TilePose& pose, double leaf, size_t max_bytes,
                                   int threads, const TileSink& sink) {
  // A tile split in four is assembled again, so a worker's memory is bounded however often the
  // map revisits a place.
  std::vector<TileRun> out;
  std::mutex sinking;
  for (bool first = true; !pending.empty(); first = false) {
    const bool alone = first && pending.size() == 1;
    std::vector<std::vector<Tile>> splits(pending.size());
    std::vector<TileRun> runs(pending.size());
    parallelFor(pending.size(), threads, [&](size_t t) {
      backend::Stopwatch watch;
      std::vector<StoredVoxel> voxels;
      TileRun& run = runs[t];
      run.assembled = tileVoxels(pending[t], cloud, pose, leaf, max_bytes, voxels, run.extent);
      run.seconds = watch.elapsed();
      if (!run.assembled) {
        splits[t] = quarters(pending[t], footprints);
        if (splits[t].empty())
          throw std::runtime_error("one voxel column of the map needs more than map.tile_memory_mb (" +
                                   std::to_string(max_bytes / (1024.0 * 1024.0)) + " MB): raise it");
        return;
      }
      const std::lock_guard<std::mutex> lock(sinking);
      sink(voxels, run, alone);
    });
    std::vector<Tile> next;
    for (size_t t = 0; t < pending.size(); ++t) {
      out.push_back(std::move(runs[t]));
      for (Tile& q : splits[t]) next.push_back(std::move(q));
    }
    pending.swap(next);
  }
  return out;
}

}  // namespace detail

namespace {

using detail::Extent;
using detail::StoredVoxel;
using detail::Tile;

constexpr size_t kBlockPoints = 4096;  // points handed to the writers at a time, read from a run at a time

}  // namespace

AssembledMap assembleMap(const MappingResult& result, const MapConfig& config, int threads, const MapTaskFiles* tasks) {
  if (threads <= 0) threads = backend::maxThreads();
  const size_t n = result.keyframe_scans.size();
  const detail::TilePose pose = [&](size_t k) -> const Eigen::Isometry3d& {
    return result.scans[static_cast<size_t>(result.keyframe_scans[k])].T_world;
  };
  const detail::TileCloud cloud = [&](size_t k, Cloud& scratch) -> const Cloud& {
    return result.keyframe_map_clouds.read(k, scratch);
  };
  const double leaf = config.voxel_size;
  const std::int64_t side = config.tile_size > 0 ? std::max<std::int64_t>(1, std::llround(config.tile_size / leaf)) : 0;

  AssembledMap map;
  Extent extent;
  if (side == 0) {
    // One grid over the whole map, held in memory.
    VoxelAccumulator grid(leaf);
    Cloud scratch;
    for (size_t k = 0; k < n; ++k) grid.add(cloud(k, scratch), pose(k));
    map.points_.reserve(grid.voxels());
    grid.forEachVoxel([&](std::uint64_t, const PointT& p) {
      map.points_.push_back({p.x, p.y, p.z, p.intensity});
      extent.add(map.points_.back());
    });
    map.tiles_ = 1;
    map.size_ = extent.points;
    if (extent.points) map.lo_ = extent.lo, map.hi_ = extent.hi;
    map.max_intensity_ = extent.max_intensity;
    return map;
  }

  // Which tiles each keyframe reaches, by one pass over its points.
  std::vector<detail::Footprint> footprints(n);
  const size_t parts = static_cast<size_t>(std::max(1, threads));  // one cloud buffer each
  detail::parallelFor(parts, threads, [&](size_t part) {
    Cloud scratch;
    for (size_t k = part * n / parts; k < (part + 1) * n / parts; ++k)
      footprints[k] = detail::footprint(cloud(k, scratch), pose(k), leaf);
  });
  std::vector<Tile> pending = detail::planTiles(footprints, side);
  const size_t max_bytes = static_cast<size_t>(config.tile_memory_mb * 1024.0 * 1024.0);

  std::vector<detail::TileRun> runs;
  if (tasks) {
    // Other machines assemble the tiles into files that the writers read in place.
    runs = detail::assembleTilesByFiles(pending, footprints, result, config, *tasks);
  } else {
    // Tile by tile, each grid's sorted voxels a run in a temporary file; the runs merge by key.
    // A map of one tile stays in memory.
    std::shared_ptr<SpillFile> file;
    runs = detail::assembleTiles(std::move(pending), footprints, cloud, pose, leaf, max_bytes, threads,
                                 [&](std::vector<StoredVoxel>& voxels, detail::TileRun& run, bool alone) {
                                   if (alone) {
                                     map.points_.reserve(voxels.size());
                                     for (const StoredVoxel& v : voxels) map.points_.push_back(v.point);
                                     return;
                                   }
                                   if (!file) file = std::make_shared<SpillFile>("map tiles", "map.tile_size=0");
                                   run.file = file;
                                   run.offset = file->append(voxels.data(), voxels.size() * sizeof(StoredVoxel));
                                   run.voxels = voxels.size();
                                 });
  }
  for (const detail::TileRun& run : runs) {
    map.tile_seconds_.push_back(run.seconds);
    if (!run.assembled) continue;
    extent.add(run.extent);
    if (run.voxels) map.runs_.push_back({run.file, run.offset, run.voxels});
    ++map.tiles_;
  }
  map.size_ = extent.points;
  if (extent.points) map.lo_ = extent.lo, map.hi_ = extent.hi;
  map.max_intensity_ = extent.max_intensity;
  return map;
}

void AssembledMap::forEachBlock(const io::PointBlock& block) const {
  if (runs_.empty()) {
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
    runs_[r].file->read(c.buffer.data(), count * sizeof(StoredVoxel), runs_[r].offset + c.read * sizeof(StoredVoxel));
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
