// Simulation: a long drive with drifting odometry and noisy GNSS fixes, truth in ENU.
#pragma once

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/pose_graph.hpp>

#include <cstdint>
#include <vector>

namespace barymap::sim {

struct GnssDriveOptions {
  double length = 2000.0;           // metres
  double step = 2.0;                // metres between poses
  double sigma_translation = 0.02;  // odometry noise per step (per axis)
  double sigma_rotation = 0.0015;   // radians per step (per axis): about 2 % drift over 2 km
  // When positive, the rotation noise per step about the body's x and y axes (roll, pitch) and z
  // (yaw) instead: a road vehicle's odometry drifts mostly in yaw.
  double sigma_roll_pitch = 0.0, sigma_yaw = 0.0;
  double fix_every = 10.0;  // metres between fixes
  double sigma_h = 1.5, sigma_v = 3.0;
  std::uint32_t seed = 42;
};

struct GnssDrive {
  backend::PoseGraph graph;                  // odometry chain, vertices at dead reckoning, first pose = I
  std::vector<Eigen::Isometry3d> truth_enu;  // T_enu_node
  std::vector<backend::GnssFix> fixes;       // noisy, in ENU
};

// A smooth random road (turns, gentle hills) from a random ENU position and heading.
GnssDrive simulateGnssDrive(const GnssDriveOptions& options);

}  // namespace barymap::sim
