// Simulation: a rotating multi-beam LiDAR ray-cast in a procedural world along a trajectory with
// loops, with ground truth, timestamps and GNSS fixes. Deterministic for a seed. Two routes: a
// small town block driven slowly at 10 Hz (the demo), and a vehicle drive on long roads with sparse
// structure, keyframe-spaced scans, a stop and a revisit (the hard regimes of real drives).
#pragma once

#include <barymap/io/point_cloud_io.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace barymap::sim {

enum class SimRoute { Block, Drive };

struct LidarSimOptions {
  SimRoute route = SimRoute::Block;
  int scans = 150;
  std::uint32_t seed = 42;
  // Sensor.
  int beams = 32;
  double vertical_fov_min_deg = -25.0;
  double vertical_fov_max_deg = 3.0;
  double azimuth_resolution_deg = 0.4;
  double max_range = 80.0;
  double range_noise = 0.02;        // metres, Gaussian
  double range_noise_per_m = 0.0;   // added to range_noise per metre of range
  double dropout = 0.0;             // fraction of returns lost
  double blocked_sector_deg = 0.0;  // azimuth sector behind the sensor (around -x) without returns
  double sensor_height = 1.8;
  // Trajectory: a rounded rectangle around the central block, driven `laps` times.
  double block_length = 24.0;
  double block_width = 16.0;
  int laps = 2;
  // Another drive of the same town (block route; the world is the seed's): > 0 starts at another
  // point of the block, odd ones drive it the other way round, with their own noise, each an hour
  // after the one before.
  std::uint32_t drive = 0;
  double scan_rate_hz = 10.0;  // times.txt spacing
  // Drive route: a circuit of roads around drive_length x drive_width metres at `speed` m/s,
  // slower in the corners; scan_spacing > 0 takes one scan every this many metres (+-30 %, so
  // irregular in time) instead of scan_rate_hz; stop_seconds > 0 stops once, a third of the way.
  double drive_length = 400.0;
  double drive_width = 150.0;
  double speed = 15.0;
  double start_speed = 0.0;  // m/s at the first scan (at most the first stretch's speed):
                             // a recording cut from a longer one starts moving
  double scan_spacing = 0.0;
  double stop_seconds = 0.0;
  double roadside = 1.0;       // density of roadside clutter (bushes, fences); 0: bare road
  double sweep_seconds = 0.0;  // drive: > 0 moves the sensor during its sweep (one turn in
                               // this time, from the scan's stamp) and gives every point its
                               // time (PCD field t, seconds after the stamp)
  // World.
  int poles = 40;
  int boxes = 30;
  int clutter = 60;
  // GNSS (gnss.csv): WGS-84 origin of the world frame, noise.
  double origin_lat = 22.3364, origin_lon = 114.2655, origin_alt = 20.0;
  double gnss_sigma_h = 0.5, gnss_sigma_v = 1.0;
  int gnss_every = 5;  // one fix per this many scans
};

struct LidarSimSequence {
  std::vector<Eigen::Isometry3d> T_world_scan;  // ground truth, world = the first scan's frame
  std::vector<double> times;
  double path_length = 0.0;
};

// Writes OUT_DIR/scans/NNNNNN.pcd, ground_truth_kitti.txt, times.txt and gnss.csv
// (time,lat,lon,alt,sigma_h,sigma_v). `progress(done, total)` is called after each scan.
LidarSimSequence simulateLidarSequence(const std::string& out_dir, const LidarSimOptions& options,
                                       const std::function<void(int, int)>& progress = {});

// The pieces, for tests: the world, the trajectory and one scan in the sensor frame.
class ProceduralWorld {
 public:
  explicit ProceduralWorld(const LidarSimOptions& options);
  // Nearest hit of the ray origin + s * dir (dir unit), s in (0, max_range]; false when none.
  // `intensity` gets a value depending on the surface and the incidence angle.
  bool cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_range, double& s,
            float& intensity) const;
  // Distance from p to the nearest surface of the world (for tests of the map).
  double distanceToSurface(const Eigen::Vector3d& p) const;

  struct Box {
    Eigen::Vector3d lo, hi;
    float reflectivity;
  };
  struct Pole {
    Eigen::Vector2d center;
    double radius, height;
    float reflectivity;
  };
  const std::vector<Box>& boxes() const { return boxes_; }
  const std::vector<Pole>& poles() const { return poles_; }
  // The primitives within `radius` of `center`: casting from there hits the same within radius.
  ProceduralWorld near(const Eigen::Vector3d& center, double radius) const;

 private:
  ProceduralWorld() = default;
  void buildTownBlock(const LidarSimOptions& options);
  void buildDriveRoads(const LidarSimOptions& options);

  std::vector<Box> boxes_;
  std::vector<Pole> poles_;
};

// The route's poses (sensor -> simulator world) and the scan times.
struct SimulatedRoute {
  std::vector<Eigen::Isometry3d> T_world_sensor;
  std::vector<Eigen::Isometry3d> T_world_sensor_end;  // at the end of each sweep (sweep_seconds)
  std::vector<double> times;
};
SimulatedRoute simulatedRoute(const LidarSimOptions& options);
std::vector<Eigen::Isometry3d> simulatedTrajectory(const LidarSimOptions& options);

// With `T_world_sensor_end` the sensor moves during the sweep (interpolated from T_world_sensor
// at azimuth 0 to it at the last azimuth), each point in the sensor frame of its own instant, and
// `time` gets each point's fraction of the sweep times options.sweep_seconds.
std::vector<io::PointXYZI> simulateScan(const ProceduralWorld& world, const Eigen::Isometry3d& T_world_sensor,
                                        const LidarSimOptions& options, std::uint32_t seed,
                                        const Eigen::Isometry3d* T_world_sensor_end = nullptr,
                                        std::vector<double>* time = nullptr);

}  // namespace barymap::sim
