// Front end: the spatial index of keyframe positions for loop candidates. PCL-free.
#pragma once

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace barymap::frontend {

// Keyframe positions in a uniform grid (cell = the search radius): a query touches 27 cells, so
// the search is O(1) per keyframe on a trajectory of bounded density, not O(n).
class LoopCandidateIndex {
 public:
  explicit LoopCandidateIndex(double cell_size);
  void clear();
  // `drive`: the recording the keyframe is from; travelled distances compare within one.
  void insert(int keyframe, const Eigen::Vector3d& position, double travelled, int drive = 0);
  // Keyframes within `radius` of `position` whose travelled distance is at most
  // `travelled - min_travel_gap` or that are from another drive than `drive`, nearest first, at
  // most `max_count`, excluding those for which `skip(keyframe)` is true.
  template <class Skip>
  std::vector<std::pair<double, int>> query(const Eigen::Vector3d& position, double travelled, double radius,
                                            double min_travel_gap, int max_count, Skip skip, int drive = 0) const;
  std::vector<std::pair<double, int>> query(const Eigen::Vector3d& position, double travelled, double radius,
                                            double min_travel_gap, int max_count) const {
    return query(position, travelled, radius, min_travel_gap, max_count, [](int) { return false; });
  }

 private:
  struct Entry {
    int keyframe;
    Eigen::Vector3d position;
    double travelled;
    int drive;
  };
  std::int64_t key(const Eigen::Vector3d& p, int dx, int dy, int dz) const;
  double cell_;
  std::unordered_map<std::int64_t, std::vector<Entry>> cells_;
};

template <class Skip>
std::vector<std::pair<double, int>> LoopCandidateIndex::query(const Eigen::Vector3d& position, double travelled,
                                                              double radius, double min_travel_gap, int max_count,
                                                              Skip skip, int drive) const {
  std::vector<std::pair<double, int>> found;
  const int reach = static_cast<int>(std::ceil(radius / cell_));
  for (int dx = -reach; dx <= reach; ++dx)
    for (int dy = -reach; dy <= reach; ++dy)
      for (int dz = -reach; dz <= reach; ++dz) {
        const auto it = cells_.find(key(position, dx, dy, dz));
        if (it == cells_.end()) continue;
        for (const Entry& e : it->second) {
          if (e.drive == drive && travelled - e.travelled < min_travel_gap) continue;
          const double d = (e.position - position).norm();
          if (d <= radius && !skip(e.keyframe)) found.emplace_back(d, e.keyframe);
        }
      }
  std::sort(found.begin(), found.end());
  if (static_cast<int>(found.size()) > max_count) found.resize(static_cast<size_t>(std::max(0, max_count)));
  return found;
}

}  // namespace barymap::frontend
