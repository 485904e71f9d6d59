// Front end: keyframe map clouds in memory or in a temporary file (see keyframe_clouds.hpp).
#include <barymap/frontend/keyframe_clouds.hpp>

#include "spill_file.hpp"

namespace barymap::frontend {

void KeyframeClouds::spill() {
  if (!spill_) spill_ = std::make_shared<SpillFile>("scale.spill_map_clouds");
}

void KeyframeClouds::push_back(const Cloud::Ptr& cloud) {
  if (!spill_) {
    entries_.push_back({cloud, nullptr, 0, 0});
    return;
  }
  // The points as they are in memory (PointT is a padded POD): read back bit for bit.
  const std::uint64_t points = cloud->size();
  const std::uint64_t at = spill_->append(cloud->points.data(), points * sizeof(PointT));
  entries_.push_back({nullptr, spill_, at, points});
}

void KeyframeClouds::append(const KeyframeClouds& other, size_t k) { entries_.push_back(other.entries_.at(k)); }

Cloud::Ptr KeyframeClouds::operator[](size_t k) const {
  const Entry& e = entries_.at(k);
  if (e.cloud) return e.cloud;
  Cloud::Ptr cloud(new Cloud);
  cloud->resize(e.points);
  e.file->read(cloud->points.data(), e.points * sizeof(PointT), e.offset);
  return cloud;
}

}  // namespace barymap::frontend
