// Front end: preprocessing filters (PCL) and the prepared scan.
#include <barymap/frontend/preprocess.hpp>

#include <barymap/backend/timing.hpp>

#include <pcl/common/transforms.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

namespace barymap::frontend {

using namespace barymap::backend;

Cloud::Ptr cropRange(const Cloud& cloud, double min_range, double max_range) {
  Cloud::Ptr out(new Cloud);
  out->reserve(cloud.size());
  const float lo = static_cast<float>(min_range * min_range), hi = static_cast<float>(max_range * max_range);
  for (const PointT& p : cloud) {
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    if (r2 >= lo && r2 <= hi) out->push_back(p);
  }
  return out;
}

namespace {
Cloud::Ptr pclVoxelGrid(const Cloud& cloud, double leaf) {
  Cloud::Ptr out(new Cloud);
  pcl::VoxelGrid<PointT> grid;
  grid.setInputCloud(cloud.makeShared());
  grid.setLeafSize(static_cast<float>(leaf), static_cast<float>(leaf), static_cast<float>(leaf));
  grid.filter(*out);
  return out;
}
}  // namespace

Cloud::Ptr voxelDownsample(const Cloud& cloud, double leaf) {
  // PCL's grid returns its input unfiltered (with a console message) beyond 2^31 voxels, e.g. a
  // map of a few km at 0.1 m: such clouds are filtered in square tiles whose sides are whole
  // numbers of voxels. PCL's voxels sit at multiples of the leaf, so the tiles give the same
  // voxels as one grid would.
  if (cloud.empty()) return Cloud::Ptr(new Cloud);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const PointT& p : cloud) {
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  }
  const Eigen::Vector3d cells = ((hi - lo) / leaf).array().floor() + 1.0;
  constexpr double kMaxCells = 1 << 30;  // half PCL's limit
  if (cells.prod() < kMaxCells) return pclVoxelGrid(cloud, leaf);
  const double side_cells = std::max(1.0, std::floor(std::sqrt(kMaxCells / cells.z())));
  const double side = side_cells * leaf;
  std::map<std::pair<std::int64_t, std::int64_t>, Cloud> tiles;
  for (const PointT& p : cloud)
    tiles[{static_cast<std::int64_t>(std::floor(p.x / side)), static_cast<std::int64_t>(std::floor(p.y / side))}]
        .push_back(p);
  Cloud::Ptr out(new Cloud);
  for (const auto& [key, tile] : tiles) *out += *pclVoxelGrid(tile, leaf);
  return out;
}

VoxelAccumulator::VoxelAccumulator(double leaf, size_t max_bytes) : leaf_(leaf), max_bytes_(max_bytes) {}

namespace {
// Voxel indices packed 21 bits per axis around zero: +-2^20 voxels, +-105 km at 0.1 m; the
// range check keeps the key from ever being 0.
constexpr std::int64_t kAxisHalf = 1 << 20;
std::uint64_t voxelKey(const Eigen::Vector3d& v) {
  return static_cast<std::uint64_t>(static_cast<std::int64_t>(v.z()) + kAxisHalf) << 42 |
         static_cast<std::uint64_t>(static_cast<std::int64_t>(v.y()) + kAxisHalf) << 21 |
         static_cast<std::uint64_t>(static_cast<std::int64_t>(v.x()) + kAxisHalf);
}
}  // namespace

VoxelAccumulator::Slot* VoxelAccumulator::slot(std::uint64_t key) {
  if (2 * (used_ + 1) > slots_.size()) {  // at most half full
    const size_t size = std::max<size_t>(1024, 2 * slots_.size());
    // While the table grows, the old and the new one are both held.
    if (max_bytes_ && (size + slots_.size()) * sizeof(Slot) > max_bytes_) {
      full_ = true;
      return nullptr;
    }
    std::vector<Slot> old(size);
    old.swap(slots_);
    used_ = 0;
    for (const Slot& s : old)
      if (s.key) *slot(s.key) = s;
  }
  // splitmix64's finaliser: neighbouring voxels land in unrelated slots.
  std::uint64_t h = (key ^ (key >> 30)) * 0xbf58476d1ce4e5b9ULL;
  h = (h ^ (h >> 27)) * 0x94d049bb133111ebULL;
  const size_t mask = slots_.size() - 1;
  for (size_t i = (h ^ (h >> 31)) & mask;; i = (i + 1) & mask) {
    if (slots_[i].key == key) return &slots_[i];
    if (slots_[i].key == 0) {
      ++used_;
      slots_[i].key = key;
      return &slots_[i];
    }
  }
}

void VoxelAccumulator::add(const Cloud& cloud, const Eigen::Isometry3d& T, const Columns* columns) {
  const double inv = 1.0 / leaf_;
  for (const PointT& p : cloud) {
    if (full_) return;
    const Eigen::Vector3d q = T * p.getVector3fMap().cast<double>();
    if (!q.allFinite()) continue;
    const Eigen::Vector3d v = voxelOf(q, inv);
    if ((v.array().abs() >= static_cast<double>(kAxisHalf)).any())
      throw std::runtime_error("a map point lies more than 2^20 voxels from the origin (map.voxel_size " +
                               std::to_string(leaf_) + " m): set a larger map.voxel_size");
    if (columns && (v.x() < columns->lo_x || v.x() >= columns->hi_x || v.y() < columns->lo_y || v.y() >= columns->hi_y))
      continue;
    Slot* s = slot(voxelKey(v));
    if (!s) return;
    s->x += q.x(), s->y += q.y(), s->z += q.z(), s->intensity += p.intensity, ++s->count;
  }
}

void VoxelAccumulator::forEachVoxel(const std::function<void(std::uint64_t key, const PointT& centroid)>& visit) const {
  // Sorted keys are z, then y, then x (the packing's order).
  std::vector<const Slot*> order;
  order.reserve(used_);
  for (const Slot& s : slots_)
    if (s.key) order.push_back(&s);
  std::sort(order.begin(), order.end(), [](const Slot* a, const Slot* b) { return a->key < b->key; });
  for (const Slot* s : order) {
    const double n = static_cast<double>(s->count);
    PointT p;
    p.x = static_cast<float>(s->x / n), p.y = static_cast<float>(s->y / n), p.z = static_cast<float>(s->z / n);
    p.intensity = static_cast<float>(s->intensity / n);
    visit(s->key, p);
  }
}

Cloud::Ptr VoxelAccumulator::cloud() const {
  Cloud::Ptr out(new Cloud);
  out->reserve(used_);
  forEachVoxel([&](std::uint64_t, const PointT& p) { out->push_back(p); });
  return out;
}

Cloud::Ptr removeOutliers(const Cloud& cloud, int neighbors, double stddev) {
  Cloud::Ptr out(new Cloud);
  pcl::StatisticalOutlierRemoval<PointT> sor;
  sor.setInputCloud(cloud.makeShared());
  sor.setMeanK(neighbors);
  sor.setStddevMulThresh(stddev);
  sor.filter(*out);
  return out;
}

Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T) {
  Cloud::Ptr out(new Cloud);
  pcl::transformPointCloud(cloud, *out, T.matrix().cast<float>());
  return out;
}

void deskew(Cloud& cloud, const std::vector<double>& time, const Vector6d& velocity) {
  if (time.size() != cloud.size() || velocity.isZero()) return;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Isometry3d T = expSE3(velocity * time[i]);
    cloud[i].getVector3fMap() = (T * cloud[i].getVector3fMap().cast<double>()).cast<float>();
  }
}

PreparedScan prepareScan(const ScanSource& source, size_t index, const MappingConfig& c, const Vector6d& velocity) {
  PreparedScan p;
  Stopwatch watch;
  Cloud raw;
  std::vector<double> time;
  try {
    p.ok = source.read(index, raw, p.error, c.preprocess.deskew ? &time : nullptr);
  } catch (const std::exception& e) {
    p.ok = false;  // a container that fails on one message: that scan is skipped, with the reason
    p.error = e.what();
  }
  p.read_seconds = watch.lap();
  if (!p.ok) return p;
  if (!time.empty()) {
    deskew(raw, time, velocity);
    p.deskewed = true;
  }
  const Cloud::Ptr cropped = cropRange(raw, c.input.min_range, c.input.max_range);
  Cloud::Ptr reg_cloud = voxelDownsample(*cropped, c.preprocess.voxel_size);
  if (c.preprocess.outlier_removal)
    reg_cloud = removeOutliers(*reg_cloud, c.preprocess.outlier_neighbors, c.preprocess.outlier_stddev);
  p.map_cloud = voxelDownsample(*cropped, c.map.voxel_size);
  p.preprocess_seconds = watch.lap();
  if (static_cast<int>(reg_cloud->size()) < c.preprocess.min_points) {
    p.ok = false;
    p.error =
        "fewer than " + std::to_string(c.preprocess.min_points) + " points after preprocessing (preprocess.min_points)";
    return p;
  }
  p.registration = prepareCloud(reg_cloud, c.registration.covariance_neighbors);
  p.covariance_seconds = watch.lap();
  return p;
}

}  // namespace barymap::frontend
