// Front end: keyframes and the edges between them, the graph the back end solves. PCL-free apart
// from the clouds a keyframe carries.
#pragma once

#include <barymap/backend/pose_graph.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/registration.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <map>
#include <memory>
#include <vector>

namespace barymap::frontend {

// The temporary file spilled clouds wait in (scale.spill_*): opaque here, defined by the library.
class SpillFile;

struct Keyframe {
  int scan = 0;  // index of its scan in the input
  Eigen::Isometry3d T_world = Eigen::Isometry3d::Identity();
  RegistrationCloud registration_cloud;  // voxelised with covariances, keyframe frame;
                                         // null once spilled: read it with cloud()
  double travelled = 0.0;                // path length at this keyframe, metres
  int drive = 0;                         // the recording it is from (a merge of several drives); travelled is within it
  int chunk = -1;                        // the chunk that tracked it, in a chunked run or a merge (else -1)

  // Where the registration cloud waits once spilled (scale.spill_registration_clouds).
  std::shared_ptr<const SpillFile> spill_file = nullptr;
  std::uint64_t spill_offset = 0, spill_points = 0;

  // The registration cloud: in memory, or read back bit for bit (thread safe; throws
  // std::runtime_error if it cannot be).
  RegistrationCloud cloud() const;
  // Moves the registration cloud to the end of `file` (once; a spilled one stays where it is).
  void spillCloud(const std::shared_ptr<SpillFile>& file);
};

// An edge between keyframes kf_a and kf_b (indices into the keyframe list).
struct KeyframeEdge {
  int kf_a = 0, kf_b = 0;
  Eigen::Isometry3d T_a_b = Eigen::Isometry3d::Identity();
  backend::Matrix6d information = backend::Matrix6d::Identity();
};

// True when a scan at T_keyframe_scan from the last keyframe has moved or turned enough.
bool isNewKeyframe(const Eigen::Isometry3d& T_keyframe_scan, const KeyframeConfig& config);

// The information of an edge from its registration's fitness (m^2) over `matches` points:
// translation variance factor * max(min_translation_variance, translation_scale * fitness /
// matches), rotation variance that times rotation_per_translation.
backend::Matrix6d edgeInformation(const VarianceConfig& variance, double fitness, int matches, double factor);

// The keyframe graph: one vertex per keyframe (id = its scan index), odometry then loop edges.
backend::PoseGraph keyframePoseGraph(const std::vector<Keyframe>& keyframes, const std::vector<KeyframeEdge>& odometry,
                                     const std::vector<KeyframeEdge>& loops);

// Where each scan that is not a keyframe sits: its reference keyframe and the pose relative to it.
struct ScanAttachment {
  int keyframe = 0;
  Eigen::Isometry3d T_kf_scan = Eigen::Isometry3d::Identity();
};

// The pose of every scan (`times.size()` of them): keyframes at their poses, attached scans by
// their keyframe, the others (unreadable) interpolated in time between their known neighbours
// (slerp and linear), or held at the nearest known one at the ends; neighbours only of the
// same drive when `drive_of_scan` is given.
std::vector<Eigen::Isometry3d> scanPoses(const std::vector<Keyframe>& keyframes,
                                         const std::map<int, ScanAttachment>& attached,
                                         const std::vector<double>& times, const std::vector<int>& drive_of_scan = {});

}  // namespace barymap::frontend
