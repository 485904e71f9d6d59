// Front end: preprocessing, the first step of the data path: range crop, voxel grids, optional
// statistical outlier removal, and a scan prepared for registration and for the map.
#pragma once

#include <barymap/backend/se3.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/registration.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace barymap::frontend {

// Keeps points with min_range <= |p| <= max_range.
Cloud::Ptr cropRange(const Cloud& cloud, double min_range, double max_range);
// PCL voxel grid (centroid of each voxel, intensity averaged), by tiles where one grid would
// exceed PCL's index range (large maps).
Cloud::Ptr voxelDownsample(const Cloud& cloud, double leaf);
// A voxel grid that takes clouds one at a time: the centroid (and mean intensity) of every point
// added to each voxel, as voxelDownsample() of their union gives it, in memory that grows with
// the occupied voxels, not the points (a map of many keyframes). Voxels sit at multiples of the
// leaf, as PCL's do; the result is ordered by voxel (z, then y, then x).
class VoxelAccumulator {
 public:
  // With `max_bytes`, the grid holds at most that much: a point that would need more is not
  // added and full() is true from then on (the caller splits the work).
  explicit VoxelAccumulator(double leaf, size_t max_bytes = 0);
  // The voxel of point `q` as indices (floor of each coordinate times `inv_leaf`, 1 / leaf).
  static Eigen::Vector3d voxelOf(const Eigen::Vector3d& q, double inv_leaf) { return (q * inv_leaf).array().floor(); }
  // Voxel indices (floor of a coordinate over the leaf) in x and y, from `lo` up to, not
  // including, `hi`: a tile of the grid.
  struct Columns {
    std::int64_t lo_x, lo_y, hi_x, hi_y;
  };
  // With `columns`, only the points whose voxel lies in them are added.
  void add(const Cloud& cloud, const Eigen::Isometry3d& T = Eigen::Isometry3d::Identity(),
           const Columns* columns = nullptr);
  size_t voxels() const { return used_; }
  bool full() const { return full_; }
  Cloud::Ptr cloud() const;
  // Every voxel's key and centroid, in the order of cloud(): ascending keys. Keys order the
  // voxels of any grid with this leaf alike, so grids of disjoint tiles merge by key into the
  // one grid of their union.
  void forEachVoxel(const std::function<void(std::uint64_t key, const PointT& centroid)>& visit) const;

 private:
  struct Slot {
    std::uint64_t key = 0;  // 21 bits per axis, offset so that 0 is no voxel
    float intensity = 0;
    std::uint32_t count = 0;
    double x = 0, y = 0, z = 0;
  };
  Slot* slot(std::uint64_t key);  // open addressing, linear probing; null when full
  double leaf_;
  size_t max_bytes_;
  std::vector<Slot> slots_;
  size_t used_ = 0;
  bool full_ = false;
};
// PCL statistical outlier removal.
Cloud::Ptr removeOutliers(const Cloud& cloud, int neighbors, double stddev);
// Applies T to every point.
Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T);

// Everything about one scan that does not depend on the others: read, cropped, voxelised for
// registration (with covariances) and for the map. Independent of the other scans, so it can be
// prepared ahead of the registration.
struct PreparedScan {
  bool ok = false;
  std::string error;               // why not, when !ok
  RegistrationCloud registration;  // the scan's frame
  Cloud::Ptr map_cloud;            // at the map's resolution
  bool deskewed = false;           // had per-point time and was deskewed
  double read_seconds = 0, preprocess_seconds = 0, covariance_seconds = 0;
};

// Moves each point measured `time[i]` seconds into the sweep to where the sensor was at its
// start, for a sensor moving with `velocity` (a twist per second in its own frame,
// [translation; rotation]): p' = exp(velocity * time[i]) p.
void deskew(Cloud& cloud, const std::vector<double>& time, const backend::Vector6d& velocity);

// Scan `index` of `source`, read and preprocessed; `velocity` (the odometry's latest) deskews
// scans with per-point time (preprocess.deskew).
PreparedScan prepareScan(const ScanSource& source, size_t index, const MappingConfig& config,
                         const backend::Vector6d& velocity = backend::Vector6d::Zero());

}  // namespace barymap::frontend
