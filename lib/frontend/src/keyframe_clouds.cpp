// Front end: keyframe map clouds in memory or in a temporary file (see keyframe_clouds.hpp).
#include <barymap/frontend/keyframe_clouds.hpp>

#include "spill_file.hpp"

namespace barymap::frontend {

void KeyframeClouds::spill() {
  if (!spill_) spill_ = std::make_shared<SpillFile>("keyframe map clouds", "scale.spill_map_clouds=false");
}

void KeyframeClouds::push_back(const Cloud::Ptr& cloud) {
  if (!spill_) {
    entries_.push_back({cloud, nullptr, 0, 0});
    return;
  }
  const std::uint64_t at = spill_->appendPoints(*cloud);
  entries_.push_back({nullptr, spill_, at, cloud->size()});
}

void KeyframeClouds::push_back(const std::shared_ptr<SpillFile>& file, std::uint64_t offset, std::uint64_t points) {
  entries_.push_back({nullptr, file, offset, points});
}

void KeyframeClouds::append(const KeyframeClouds& other, size_t k) { entries_.push_back(other.entries_.at(k)); }

Cloud::Ptr KeyframeClouds::operator[](size_t k) const {
  const Entry& e = entries_.at(k);
  if (e.cloud) return e.cloud;
  Cloud::Ptr cloud(new Cloud);
  e.file->readPoints(*cloud, e.points, e.offset);
  return cloud;
}

KeyframeClouds::Location KeyframeClouds::location(size_t k) const {
  const Entry& e = entries_.at(k);
  return {e.file, e.offset, e.points};
}

const Cloud& KeyframeClouds::read(size_t k, Cloud& scratch) const {
  const Entry& e = entries_.at(k);
  if (e.cloud) return *e.cloud;
  e.file->readPoints(scratch, e.points, e.offset);
  return scratch;
}

}  // namespace barymap::frontend
