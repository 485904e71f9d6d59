// Tests: a simulated scan prepared for registration as the mapper prepares scans.
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/frontend/registration.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include <cstdint>
#include <memory>
#include <vector>

namespace barymap::test {

// The scan the simulator takes at T_world_sensor, cropped, voxelised and with its covariances,
// with the default configuration's ranges, voxel and neighbours.
inline frontend::RegistrationCloud simulatedScan(const sim::ProceduralWorld& world, const sim::LidarSimOptions& o,
                                                 const Eigen::Isometry3d& T_world_sensor, std::uint32_t seed) {
  frontend::Cloud::Ptr cloud(new frontend::Cloud);
  for (const auto& p : sim::simulateScan(world, T_world_sensor, o, seed)) {
    frontend::PointT q;
    q.x = p.x, q.y = p.y, q.z = p.z, q.intensity = p.intensity;
    cloud->push_back(q);
  }
  const frontend::MappingConfig c;
  return frontend::prepareCloud(
      frontend::voxelDownsample(*frontend::cropRange(*cloud, c.input.min_range, c.input.max_range),
                                c.preprocess.voxel_size),
      c.registration.covariance_neighbors);
}

// A stretch of the simulator's drive seen by a light 16-beam sensor: its world, its trajectory
// and the truth in the first scan's frame, and scan i as the mapper prepares it.
struct SimulatedDrive {
  sim::LidarSimOptions options;
  std::unique_ptr<sim::ProceduralWorld> world;
  std::vector<Eigen::Isometry3d> trajectory;  // the simulator's world
  std::vector<Eigen::Isometry3d> truth;       // in the first scan's frame
  SimulatedDrive() {
    options.beams = 16;
    options.azimuth_resolution_deg = 0.8;
    world = std::make_unique<sim::ProceduralWorld>(options);
    trajectory = sim::simulatedTrajectory(options);
    for (const Eigen::Isometry3d& T : trajectory) truth.push_back(trajectory[0].inverse() * T);
  }
  frontend::RegistrationCloud scan(int i) const { return simulatedScan(*world, options, trajectory[i], 100 + i); }
};

}  // namespace barymap::test
