// Front end: keyframes, their edges and the per-scan poses.
#include <barymap/frontend/keyframe_graph.hpp>

#include "spill_file.hpp"

#include <stdexcept>

#include <barymap/backend/se3.hpp>

#include <algorithm>
#include <cmath>

namespace barymap::frontend {

using namespace barymap::backend;

RegistrationCloud Keyframe::cloud() const {
  if (registration_cloud.points) return registration_cloud;
  RegistrationCloud c;
  spill_file->readPoints(*c.points, spill_points, spill_offset);
  c.covariances->resize(spill_points);
  spill_file->read(c.covariances->data(), spill_points * sizeof(Eigen::Matrix3d),
                   spill_offset + spill_points * SpillFile::kPackedPointBytes);
  for (const Eigen::Matrix3d& C : *c.covariances)
    if (!C.allFinite())
      throw std::runtime_error("a keyframe's stored registration cloud holds a value that is not finite");
  return c;
}

void Keyframe::spillCloud(const std::shared_ptr<SpillFile>& file) {
  if (!registration_cloud.points) return;
  // The points packed, then the covariances as they are in memory (a fragment's clouds.bin has
  // this layout too): read back bit for bit.
  const std::uint64_t n = registration_cloud.points->size();
  if (registration_cloud.covariances->size() != n)
    throw std::logic_error("a registration cloud without its covariances");
  spill_offset = file->appendPoints(*registration_cloud.points);
  file->append(registration_cloud.covariances->data(), n * sizeof(Eigen::Matrix3d));
  spill_points = n;
  spill_file = file;
  registration_cloud.points.reset();
  registration_cloud.covariances.reset();
}

bool isNewKeyframe(const Eigen::Isometry3d& T_keyframe_scan, const KeyframeConfig& config) {
  const double angle_deg = logSO3(T_keyframe_scan.linear()).norm() * 180.0 / M_PI;
  return T_keyframe_scan.translation().norm() >= config.min_distance || angle_deg >= config.min_rotation_deg;
}

Matrix6d edgeInformation(const VarianceConfig& v, double fitness, int matches, double factor) {
  // The fitness is the matches' mean squared distance; the pose is fixed by all of them, so its
  // variance is that over their number (translation_scale: how many neighbours share one error).
  const double st2 =
      factor * std::max(v.min_translation_variance, v.translation_scale * fitness / std::max(1, matches));
  const double sr2 = st2 * v.rotation_per_translation;
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << 1 / st2, 1 / st2, 1 / st2, 1 / sr2, 1 / sr2, 1 / sr2;
  return info;
}

PoseGraph keyframePoseGraph(const std::vector<Keyframe>& keyframes, const std::vector<KeyframeEdge>& odometry,
                            const std::vector<KeyframeEdge>& loops) {
  PoseGraph g;
  for (const Keyframe& kf : keyframes) g.addNode(kf.scan, kf.T_world);
  for (const KeyframeEdge& e : odometry)
    g.addEdge(keyframes[e.kf_a].scan, keyframes[e.kf_b].scan, e.T_a_b, e.information, EdgeKind::Odometry);
  for (const KeyframeEdge& e : loops)
    g.addEdge(keyframes[e.kf_a].scan, keyframes[e.kf_b].scan, e.T_a_b, e.information, EdgeKind::Loop);
  return g;
}

std::vector<Eigen::Isometry3d> scanPoses(const std::vector<Keyframe>& keyframes,
                                         const std::map<int, ScanAttachment>& attached,
                                         const std::vector<double>& times, const std::vector<int>& drive_of_scan) {
  const int n = static_cast<int>(times.size());
  std::vector<Eigen::Isometry3d> T(n, Eigen::Isometry3d::Identity());
  std::vector<bool> known(n, false);
  for (const Keyframe& kf : keyframes) T[kf.scan] = kf.T_world, known[kf.scan] = true;
  for (const auto& [scan, a] : attached) {
    T[scan] = keyframes[a.keyframe].T_world * a.T_kf_scan;
    known[scan] = true;
  }
  for (int i = 0; i < n; ++i) {
    if (known[i]) continue;
    const auto other = [&](int j) { return !drive_of_scan.empty() && drive_of_scan[j] != drive_of_scan[i]; };
    int a = i - 1, b = i + 1;
    while (a >= 0 && !known[a] && !other(a)) --a;
    while (b < n && !known[b] && !other(b)) ++b;
    if (a >= 0 && other(a)) a = -1;
    if (b < n && other(b)) b = n;
    if (a < 0 && b >= n) continue;
    if (a < 0)
      T[i] = T[b];
    else if (b >= n)
      T[i] = T[a];
    else {
      const double ta = times[a], tb = times[b], t = times[i];
      const double s = tb > ta ? std::clamp((t - ta) / (tb - ta), 0.0, 1.0) : double(i - a) / (b - a);
      T[i] = interpolatePose(T[a], T[b], s);
    }
  }
  return T;
}

}  // namespace barymap::frontend
