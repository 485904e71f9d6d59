// Tests: a simulated scan prepared for registration as the mapper prepares scans.
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/frontend/registration.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include <cstdint>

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

}  // namespace barymap::test
