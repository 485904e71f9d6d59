// Front end: the loop-candidate grid.
#include <barymap/frontend/loop_candidates.hpp>

#include <cmath>

namespace barymap::frontend {

LoopCandidateIndex::LoopCandidateIndex(double cell_size) : cell_(cell_size) {}

void LoopCandidateIndex::clear() { cells_.clear(); }

std::int64_t LoopCandidateIndex::key(const Eigen::Vector3d& p, int dx, int dy, int dz) const {
  const auto c = [&](double v, int d) { return (static_cast<std::int64_t>(std::floor(v / cell_)) + d) & 0x1FFFFF; };
  return (c(p.x(), dx) << 42) | (c(p.y(), dy) << 21) | c(p.z(), dz);
}

void LoopCandidateIndex::insert(int keyframe, const Eigen::Vector3d& position, double travelled, int drive) {
  cells_[key(position, 0, 0, 0)].push_back({keyframe, position, travelled, drive});
}

}  // namespace barymap::frontend
