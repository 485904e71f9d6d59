// Front end: configuration, scan readers, keyframes, loop candidates, registration.
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_candidates.hpp>
#include <barymap/frontend/map_export.hpp>
#include <barymap/frontend/preprocess.hpp>
#include <barymap/frontend/registration.hpp>
#include <barymap/frontend/report.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <barymap/backend/se3.hpp>
#include <barymap/io/point_cloud_io.hpp>
#include <barymap/io/ros_messages.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include "../support/scratch.hpp"
#include "../support/simulated_scan.hpp"
#include "flann_kdtree.hpp"
#include "parallel_gicp.hpp"
#include "spill_file.hpp"

#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/gicp.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <thread>
#include <tuple>

namespace barymap::frontend {

using namespace barymap::backend;
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = barymap::test::scratchDir() / ("barymap_frontend_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(Config, DefaultYamlEqualsTheBuiltInDefaults) {
  const MappingConfig loaded = loadMappingConfig(std::string(BARYMAP_SOURCE_DIR) + "/config/default.yaml");
  EXPECT_EQ(toYaml(loaded), toYaml(MappingConfig{}));
}

// The limits a status is judged by: the degraded share and, when given, the lost window.
RegistrationConfig limits(double max_degraded_share, int lost_window = 0) {
  RegistrationConfig c;
  c.max_degraded_share = max_degraded_share;
  c.lost_window = lost_window;
  return c;
}

// The run's status counts degraded and degenerate scans over the registered ones (skipped scans
// do not count, and do not break a range) and names them as ranges.
TEST(Status, DegradedShareAndRangesByDefinition) {
  MappingResult r;
  r.scans.resize(12);
  r.scans[3].skipped = true;
  r.scans[2].step.degraded = r.scans[4].step.degraded = true;  // 2, (3 skipped), 4: one range
  r.scans[5].step.degenerate = true;
  r.scans[9].step.degraded = true;
  r.scans[10].step.degenerate = r.scans[10].step.ambiguous = true;
  r.scans[11].step.degenerate = r.scans[11].step.speed_jump = true;
  const MappingStatus s = mappingStatus(r, limits(0.3));
  EXPECT_EQ(s.degraded_scans, 6);
  EXPECT_EQ(s.unregistered, 3);    // 2, 4, 9
  EXPECT_EQ(s.ambiguous, 1);       // 10
  EXPECT_EQ(s.speed_jumps, 1);     // 11
  EXPECT_EQ(s.open_direction, 1);  // 5
  EXPECT_NEAR(s.degraded_share, 6.0 / 11.0, 1e-12);
  EXPECT_TRUE(s.degraded);
  EXPECT_EQ(s.ranges, (std::vector<std::string>{"2-5", "9-11"}));
  EXPECT_FALSE(mappingStatus(r, limits(0.6)).degraded);
  // The skipped scan makes the run partial; degraded takes precedence in the one-word status.
  EXPECT_TRUE(s.partial);
  EXPECT_EQ(s.skipped_inputs, 1);
  EXPECT_STREQ(toString(s), "degraded");
  EXPECT_STREQ(toString(mappingStatus(r, limits(0.6))), "partial");
  r.scans[3].skipped = false;
  EXPECT_STREQ(toString(mappingStatus(r, limits(0.6))), "ok");
  r.skipped_entries.push_back({"000007.pcd", "a link that dangles"});
  EXPECT_EQ(mappingStatus(r, limits(0.6)).skipped_inputs, 1);
  // Unusable GNSS lines are skipped input too.
  EXPECT_EQ(mappingStatus(r, limits(0.6), 2).skipped_inputs, 3);
}

// However long the run, a stretch where most of `lost_window` consecutive scans are undecided
// (unregistered, ambiguous, a speed jump) makes it degraded, named from its first such scan to its
// last; half of them, scans spread out, or a direction left open (the prior's) do not; skipped
// scans are not counted in a window.
TEST(Status, ALostStretchDegradesALongRun) {
  MappingResult r;
  r.scans.resize(1000);
  for (int k = 100; k < 111; ++k) r.scans[k].step.degenerate = true;  // 11 of the 20 scans 100-119...
  EXPECT_TRUE(mappingStatus(r, limits(0.1, 20)).lost.empty());        // ...with a direction open
  for (int k = 100; k < 111; ++k) (k % 2 ? r.scans[k].step.ambiguous : r.scans[k].step.speed_jump) = true;
  for (int k = 500; k < 1000; k += 25) r.scans[k].step.degraded = true;
  MappingStatus s = mappingStatus(r, limits(0.1, 20));
  EXPECT_LT(s.degraded_share, 0.05);
  EXPECT_EQ(s.lost, (std::vector<std::string>{"100-110"}));
  EXPECT_TRUE(s.degraded);
  EXPECT_FALSE(mappingStatus(r, limits(0.1, 0)).degraded);   // not judged
  EXPECT_FALSE(mappingStatus(r, limits(0.1, 22)).degraded);  // 11 of 22: half, not most
  r.scans[110].step = OdometryStep();                        // 10 of 20
  EXPECT_TRUE(mappingStatus(r, limits(0.1, 20)).lost.empty());
  // Skipped scans between weak ones leave the window's registered scans mostly weak.
  for (int k = 111; k < 131; ++k) r.scans[k].skipped = true;
  r.scans[131].step.degraded = r.scans[132].step.degraded = true;
  s = mappingStatus(r, limits(0.1, 20));
  EXPECT_EQ(s.lost, (std::vector<std::string>{"100-132"}));
  // Two lost stretches apart are named apart; the second ends at 725, weak and in a lost window.
  for (int k = 700; k < 720; ++k) r.scans[k].step.degraded = true;
  s = mappingStatus(r, limits(0.1, 20));
  EXPECT_EQ(s.lost, (std::vector<std::string>{"100-132", "700-725"}));
}

// A 10,000-scan run's report.html stays light: its curves are decimated to at most 4,000 points
// (the page says so), every step is still counted, and the file is a few MB, not tens.
TEST(ReportHtml, ALongRunIsDecimatedAndStaysSmall) {
  MappingResult r;
  const int n = 10000;
  r.scans.resize(n);
  for (int i = 0; i < n; ++i) {
    r.scans[i].file = {"", std::to_string(i) + ".pcd", 0.1 * i};
    r.scans[i].T_world.translation() = Eigen::Vector3d(50 * std::cos(i * 1e-3), 50 * std::sin(i * 1e-3), 0.01 * i);
    r.scans[i].step.fitness = 0.01 + 1e-6 * i;
    r.scans[i].step.decision = i % 97 == 0 ? StepDecision::Retry : StepDecision::Scan;
    r.scans[i].step.degenerate = i >= 5000 && i < 5100;
  }
  for (int k = 0; k < 50; ++k) r.loops.push_back({200 * k + 100, 200 * k, 3.0, 0.02, 0.8, 0.5, k % 2 == 0, "offset"});
  r.gnss_residuals = {
      {10, Eigen::Vector3d(50, 0, 0), 0.5}, {20, Eigen::Vector3d(49, 1, 0), 1.5}, {30, Eigen::Vector3d(48, 2, 0), 2.5}};
  r.chunk_spans = {{"frag_a", 0, 5000, -1}, {"frag_b", 5001, 9999, 5000}};
  RunFacts facts;
  facts.input = "simulated <10k> & more";
  const std::string html = mappingReportHtml(r, MappingConfig{}, facts);
  EXPECT_LT(html.size(), 15u << 20);
  EXPECT_NE(html.find("10000 scans: one in 3 is plotted"), std::string::npos);
  EXPECT_NE(html.find("data-steps=\"10000\""), std::string::npos);
  EXPECT_NE(html.find("data-range=\"5000-5099\""), std::string::npos);
  EXPECT_NE(html.find("simulated &lt;10k&gt; &amp; more"), std::string::npos);  // escaped
  // GNSS: every fix drawn, the residuals summarised; a merge's fragments and where they joined.
  EXPECT_NE(html.find("3 fused; distance of the solved antenna from its fix: median 1.5 m, largest 2.5 m"),
            std::string::npos);
  size_t fixes = 0;
  for (size_t at = html.find("class=\"fix\""); at != std::string::npos; at = html.find("class=\"fix\"", at + 1))
    ++fixes;
  EXPECT_EQ(fixes, 3u);
  EXPECT_NE(html.find("<tr><td>5001-9999</td><td>frag_b</td><td>5000</td></tr>"), std::string::npos);
  for (size_t at = html.find("data-points=\""); at != std::string::npos; at = html.find("data-points=\"", at + 1))
    EXPECT_LE(std::stoi(html.substr(at + 13)), 4000);
  std::ofstream(fs::temp_directory_path() / "barymap_report_10k.html") << html;  // for tests/benchmarks
}

// The unit of per-point stamps comes from their spread: a 0.1 s sweep in s, us or ns (absolute
// or relative) gives the same seconds after the earliest point.
TEST(ScanTime, RelativeSecondsInAnyUnit) {
  const std::vector<double> want = {0.0, 0.05, 0.1};
  for (const std::vector<double>& stamps :
       {std::vector<double>{1700000000.0, 1700000000.05, 1700000000.1}, std::vector<double>{0.0, 5e4, 1e5},
        std::vector<double>{1.7e18, 1.7e18 + 5e7, 1.7e18 + 1e8}}) {
    const std::vector<double> got = relativeSeconds(stamps);
    ASSERT_EQ(got.size(), 3u);
    for (size_t k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], 1e-6);
  }
  EXPECT_TRUE(relativeSeconds({5.0, 5.0}).empty());  // no spread: nothing to deskew with
}

// Deskewing undoes the motion during a sweep: points of a static wall seen by a sensor moving at
// 15 m/s and turning 20 deg/s, each in the sensor frame of its own instant, come back to the
// wall as seen from the sweep's start.
TEST(Deskew, UndoesTheMotionDuringASweep) {
  Vector6d v;
  v << 15.0, 0.5, 0.0, 0.0, 0.0, 20.0 * M_PI / 180;
  Cloud cloud, truth;
  std::vector<double> time;
  for (int k = 0; k < 200; ++k) {
    const double t = 0.1 * k / 200;
    PointT p;  // a wall x = 20 in the start frame, sampled along y
    p.getVector3fMap() = Eigen::Vector3f(20.0f, -10.0f + 0.1f * k, 1.0f);
    truth.push_back(p);
    PointT q = p;  // as measured at time t, from the sensor's pose then
    q.getVector3fMap() = (expSE3(v * t).inverse() * p.getVector3fMap().cast<double>()).cast<float>();
    cloud.push_back(q);
    time.push_back(t);
  }
  deskew(cloud, time, v);
  double worst = 0.0;
  for (size_t k = 0; k < cloud.size(); ++k)
    worst = std::max(worst, double((cloud[k].getVector3fMap() - truth[k].getVector3fMap()).norm()));
  EXPECT_LT(worst, 1e-4);
}

// Every per-point time layout drivers write, in a PointCloud2 as the bag readers decode it, gives
// a simulated moving sweep (20 m/s, 10 deg/s, 0.1 s) its points within 1 cm of where they are,
// seen from the sweep's start (the simulator's own poses), and as deskewing with the true times:
// `time` float32 s relative (Velodyne), `t` uint32 ns relative (Ouster), `timestamp` float64 s
// absolute (Hesai), `offset_time` uint32 ns (Livox), `time_sec` + `time_nsec` absolute (Robosense).
TEST(Deskew, EveryDriversTimeLayoutDeskewsLikeTheTrueTimes) {
  sim::LidarSimOptions o;
  o.route = sim::SimRoute::Drive;
  o.sweep_seconds = 0.1;
  const sim::ProceduralWorld world(o);
  Vector6d v;
  v << 20.0, 0.0, 0.0, 0.0, 0.0, 10.0 * M_PI / 180;
  const Eigen::Isometry3d start = sim::simulatedTrajectory(o)[20], end = start * expSE3(v * 0.1);
  std::vector<double> truth_time;
  const std::vector<io::PointXYZI> points = sim::simulateScan(world, start, o, 5, &end, &truth_time);
  ASSERT_GT(points.size(), 1000u);
  // Where each point is, from the start: the simulator measured it from its pose at that instant.
  std::vector<Eigen::Vector3f> truth;
  for (size_t k = 0; k < points.size(); ++k) {
    const Eigen::Isometry3d at = interpolatePose(start, end, truth_time[k] / o.sweep_seconds);
    const Eigen::Vector3d p(points[k].x, points[k].y, points[k].z);
    truth.push_back((start.inverse() * at * p).cast<float>());
  }
  Cloud expected;
  std::string error;
  std::vector<double> relative;
  ASSERT_TRUE(toScan(points, truth_time, expected, error, &relative)) << error;
  Cloud raw = expected;
  deskew(expected, relative, v);
  double moved = 0.0;
  for (size_t k = 0; k < raw.size(); ++k)
    moved = std::max(moved, double((raw[k].getVector3fMap() - expected[k].getVector3fMap()).norm()));
  EXPECT_GT(moved, 1.0) << "the sweep's motion must matter for the test to tell";

  const double stamp = 1700000000.0;  // the absolute layouts: seconds since the epoch
  struct Layout {
    const char* name;
    std::vector<io::PointField> time_fields;  // after x y z intensity (16 bytes)
    int point_step;
  };
  const std::vector<Layout> layouts = {
      {"time float32 s", {{"time", 16, 7, 1}}, 20},
      {"t uint32 ns", {{"t", 16, 6, 1}}, 20},
      {"timestamp float64 s", {{"timestamp", 16, 8, 1}}, 24},
      {"offset_time uint32 ns", {{"offset_time", 16, 6, 1}}, 20},
      {"time_sec + time_nsec", {{"time_sec", 16, 6, 1}, {"time_nsec", 20, 6, 1}}, 24},
  };
  for (const Layout& l : layouts) {
    io::CloudLayout layout;
    layout.height = 1, layout.width = static_cast<std::uint32_t>(points.size());
    layout.point_step = static_cast<std::uint32_t>(l.point_step), layout.row_step = layout.point_step * layout.width;
    layout.fields = {{"x", 0, 7, 1}, {"y", 4, 7, 1}, {"z", 8, 7, 1}, {"intensity", 12, 7, 1}};
    layout.fields.insert(layout.fields.end(), l.time_fields.begin(), l.time_fields.end());
    std::vector<std::uint8_t> data(layout.row_step);
    for (size_t k = 0; k < points.size(); ++k) {
      std::uint8_t* p = data.data() + k * layout.point_step;
      std::memcpy(p, &points[k], 16);
      const double t = truth_time[k] - truth_time.front();  // seconds into the sweep
      const std::string name = l.time_fields[0].name;
      if (name == "time") {
        const float f = static_cast<float>(t);
        std::memcpy(p + 16, &f, 4);
      } else if (name == "t" || name == "offset_time") {
        const auto ns = static_cast<std::uint32_t>(std::llround(t * 1e9));
        std::memcpy(p + 16, &ns, 4);
      } else if (name == "timestamp") {
        const double abs = stamp + t;
        std::memcpy(p + 16, &abs, 8);
      } else {
        const std::uint32_t sec = static_cast<std::uint32_t>(stamp),
                            nsec = static_cast<std::uint32_t>(std::llround(t * 1e9));
        std::memcpy(p + 16, &sec, 4);
        std::memcpy(p + 20, &nsec, 4);
      }
    }
    std::vector<io::PointXYZI> decoded;
    std::vector<double> raw_time;
    io::decodeCloud(layout, data.data(), data.size(), decoded, &raw_time);
    Cloud got;
    std::vector<double> seconds;
    ASSERT_TRUE(toScan(decoded, raw_time, got, error, &seconds)) << l.name << ": " << error;
    ASSERT_EQ(seconds.size(), got.size()) << l.name << ": no per-point time read";
    deskew(got, seconds, v);
    double worst = 0.0;
    for (size_t k = 0; k < got.size(); ++k)
      worst = std::max(worst, double((got[k].getVector3fMap() - expected[k].getVector3fMap()).norm()));
    EXPECT_LT(worst, 1e-4) << l.name;  // float32 seconds: 1e-8 s of a 0.1 s sweep, 2e-7 m
    double off = 0.0;
    for (size_t k = 0; k < got.size(); ++k) off = std::max(off, double((got[k].getVector3fMap() - truth[k]).norm()));
    EXPECT_LT(off, 0.01) << l.name;
  }
}

// A cloud spanning 3 km x 3 km x 10 m at a 0.1 m leaf (9e10 cells, beyond PCL's 2^31) is still
// filtered: 2,000 clusters of 4 points, each inside one voxel, give 2,000 points (PCL's grid alone
// returned all 8,000).
TEST(Preprocess, VoxelGridFiltersMapsBeyondPclsIndexRange) {
  Cloud cloud;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> cell(0, 29999), up(0, 99);
  for (int c = 0; c < 2000; ++c) {
    const double x = 0.1 * cell(rng) + 0.05, y = 0.1 * cell(rng) + 0.05, z = 0.1 * up(rng) + 0.05;
    for (int k = 0; k < 4; ++k) {
      PointT p;
      p.x = static_cast<float>(x + 0.01 * (k % 2)), p.y = static_cast<float>(y + 0.01 * (k / 2));
      p.z = static_cast<float>(z);
      cloud.push_back(p);
    }
  }
  std::set<std::tuple<int, int, int>> distinct;  // clusters that happened to share a voxel count once
  for (size_t k = 0; k < cloud.size(); k += 4)
    distinct.insert({static_cast<int>(std::floor(cloud[k].x / 0.1)), static_cast<int>(std::floor(cloud[k].y / 0.1)),
                     static_cast<int>(std::floor(cloud[k].z / 0.1))});
  EXPECT_EQ(voxelDownsample(cloud, 0.1)->size(), distinct.size());
}

// The map's grid, fed keyframe by keyframe (each moved by its pose), gives what PCL's grid gives
// for the union of the moved clouds: the same voxels, centroids and mean intensities. Beyond PCL's
// index range (2^31 voxels) it keeps filtering: a 6 km square at 0.1 m.
TEST(Preprocess, VoxelAccumulatorEqualsOneGridOverTheUnion) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> coord(-20.0f, 20.0f), value(0.0f, 255.0f);
  VoxelAccumulator grid(0.25);
  Cloud all;
  for (int k = 0; k < 5; ++k) {
    Cloud part;
    for (int i = 0; i < 4000; ++i) {
      PointT p;
      p.x = coord(rng), p.y = coord(rng), p.z = 0.1f * coord(rng), p.intensity = value(rng);
      part.push_back(p);
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translate(Eigen::Vector3d(3.0 * k, -1.0 * k, 0.5));
    T.rotate(Eigen::AngleAxisd(0.3 * k, Eigen::Vector3d::UnitZ()));
    grid.add(part, T);
    all += *transformed(part, T);
  }
  const Cloud::Ptr ours = grid.cloud(), pcl_grid = voxelDownsample(all, 0.25);
  ASSERT_EQ(ours->size(), pcl_grid->size());
  ASSERT_EQ(grid.voxels(), ours->size());
  const auto key = [](const PointT& p) {
    return std::make_tuple(static_cast<int>(std::floor(p.x / 0.25)), static_cast<int>(std::floor(p.y / 0.25)),
                           static_cast<int>(std::floor(p.z / 0.25)));
  };
  std::map<std::tuple<int, int, int>, PointT> expected;
  for (const PointT& p : *pcl_grid) expected[key(p)] = p;
  for (const PointT& p : *ours) {
    const auto it = expected.find(key(p));
    ASSERT_NE(it, expected.end());
    EXPECT_NEAR(p.x, it->second.x, 1e-4);
    EXPECT_NEAR(p.y, it->second.y, 1e-4);
    EXPECT_NEAR(p.z, it->second.z, 1e-4);
    EXPECT_NEAR(p.intensity, it->second.intensity, 1e-2);
  }

  VoxelAccumulator wide(0.1);
  Cloud corners;
  for (double x : {0.05, 6000.05})
    for (double y : {0.05, 6000.05})
      for (int k = 0; k < 3; ++k) {
        PointT p;
        p.x = static_cast<float>(x + 0.01 * k), p.y = static_cast<float>(y), p.z = 0.05f;
        corners.push_back(p);
      }
  wide.add(corners);
  EXPECT_EQ(wide.cloud()->size(), 4u);  // 3 points per corner, one voxel each
}

// The map assembled by tiles is the map of one grid: the same points in the same order, bit for
// bit, whatever the tile (smaller than a keyframe, across the origin, spilled clouds or not,
// one thread or two, tiles split again for their memory); its size, bounds and largest
// intensity are those of its points.
TEST(MapAssembly, TilesGiveTheOneGridsPointsInItsOrder) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> coord(-15.0f, 15.0f), value(0.0f, 90.0f);
  MappingResult r;
  for (int k = 0; k < 24; ++k) {
    if (k == 12) r.keyframe_map_clouds.spill();  // the second half waits in a temporary file
    Cloud::Ptr cloud(new Cloud);
    for (int i = 0; i < 3000; ++i) {
      PointT p;
      p.x = coord(rng), p.y = coord(rng), p.z = 0.1f * coord(rng), p.intensity = value(rng);
      cloud->push_back(p);
    }
    ScanRecord scan;
    scan.T_world.translate(Eigen::Vector3d(-40.0 + 4.0 * k, 10.0 * std::sin(0.4 * k), 0.2 * k));
    scan.T_world.rotate(Eigen::AngleAxisd(0.35 * k, Eigen::Vector3d::UnitZ()));
    r.scans.push_back(scan);
    r.keyframe_scans.push_back(k);
    r.keyframe_map_clouds.push_back(cloud);
  }

  MapConfig config;
  config.voxel_size = 0.3;
  config.tile_size = 0;
  const AssembledMap whole = assembleMap(r, config, 1);
  const Cloud::Ptr expected = whole.cloud();
  EXPECT_EQ(whole.tiles(), 1);
  ASSERT_GT(expected->size(), 10000u);
  VoxelAccumulator union_grid(0.3);
  for (int k = 0; k < 24; ++k) union_grid.add(*r.keyframe_map_clouds[k], r.scans[k].T_world);
  ASSERT_EQ(union_grid.voxels(), expected->size());
  // 1 MB holds a table of 16,384 voxel slots: at most 8,192 voxels a tile.
  for (const auto& [tile, memory_mb] : std::vector<std::pair<double, double>>{
           {2.9, 256}, {7.0, 256}, {25.0, 256}, {1000.0, 256}, {1000.0, 1}, {25.0, 1}})
    for (int threads : {1, 2}) {
      config.tile_size = tile;
      config.tile_memory_mb = memory_mb;
      const AssembledMap tiled = assembleMap(r, config, threads);
      const Cloud::Ptr got = tiled.cloud();
      if (tile < 100) {
        EXPECT_GT(tiled.tiles(), 3) << tile;
      }
      if (memory_mb == 1) {
        EXPECT_GE(tiled.tiles(), static_cast<int>(expected->size() / 8192) + 1) << tile;
      }
      ASSERT_EQ(tiled.size(), expected->size()) << tile;
      ASSERT_EQ(got->size(), expected->size()) << tile;
      for (size_t i = 0; i < got->size(); ++i) {
        const PointT &a = (*got)[i], &b = (*expected)[i];
        ASSERT_TRUE(a.x == b.x && a.y == b.y && a.z == b.z && a.intensity == b.intensity)
            << "tile " << tile << ", point " << i;
      }
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
      float top = 0;
      for (const PointT& p : *got) {
        lo = lo.cwiseMin(p.getVector3fMap().cast<double>()), hi = hi.cwiseMax(p.getVector3fMap().cast<double>());
        top = std::max(top, p.intensity);
      }
      EXPECT_EQ(tiled.lo(), lo);
      EXPECT_EQ(tiled.hi(), hi);
      EXPECT_EQ(tiled.maxIntensity(), top);
    }
}

// The tiles handed to other processes (merge --verify-dir, barymap assemble) give the map of
// this one, bit for bit: clouds in memory and clouds read in place from a file, tiles split again
// for their memory, parts in any order; the parts' files are gone afterwards, one left by an
// earlier run is not taken, a part that never comes is an error naming the command, and a jobs
// file cut short is refused by name.
TEST(MapAssembly, TilesAssembledElsewhereGiveTheSameMap) {
  const fs::path dir = scratch("tiles_elsewhere");
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> coord(-12.0f, 12.0f), value(0.0f, 50.0f);
  // Keyframes 8-15 lie in a file, as a fragment's clouds do.
  const std::string clouds_path = (dir / "clouds.bin").string();
  std::vector<std::pair<std::uint64_t, std::uint64_t>> where;  // offset, points
  MappingResult r;
  {
    std::ofstream f(clouds_path, std::ios::binary);
    for (int k = 0; k < 16; ++k) {
      Cloud::Ptr cloud(new Cloud);
      for (int i = 0; i < 2500; ++i) cloud->push_back(PointT(coord(rng), coord(rng), 0.1f * coord(rng), value(rng)));
      ScanRecord scan;
      scan.T_world.translate(Eigen::Vector3d(-30.0 + 4.0 * k, 6.0 * std::cos(0.5 * k), 0.1 * k));
      scan.T_world.rotate(Eigen::AngleAxisd(0.3 * k, Eigen::Vector3d::UnitZ()));
      r.scans.push_back(scan);
      r.keyframe_scans.push_back(k);
      if (k < 8) {
        r.keyframe_map_clouds.push_back(cloud);
        continue;
      }
      where.emplace_back(static_cast<std::uint64_t>(f.tellp()), cloud->size());
      for (const PointT& p : *cloud) {
        const float packed[4] = {p.x, p.y, p.z, p.intensity};
        f.write(reinterpret_cast<const char*>(packed), sizeof packed);
      }
    }
  }
  const std::shared_ptr<SpillFile> in_place = SpillFile::existing(clouds_path);
  for (const auto& [offset, points] : where) r.keyframe_map_clouds.push_back(in_place, offset, points);

  MapConfig config;
  config.voxel_size = 0.25;
  const std::string tasks_dir = (dir / "tasks").string();
  for (const auto& [tile, memory_mb] : std::vector<std::pair<double, double>>{{6.0, 256}, {40.0, 1}}) {
    config.tile_size = tile;
    config.tile_memory_mb = memory_mb;
    const AssembledMap here = assembleMap(r, config, 2);
    const Cloud::Ptr expected = here.cloud();
    ASSERT_GT(expected->size(), 20000u);
    ASSERT_GT(here.tiles(), 3);
    if (memory_mb == 1) {
      ASSERT_GT(here.tileSeconds().size(), static_cast<size_t>(here.tiles())) << "no tile was split";
    }
    fs::create_directories(tasks_dir);
    std::ofstream((fs::path(tasks_dir) / "tiles.part-0.index").string()) << "left by an earlier run";
    // The "workers": the parts in reverse order, as soon as the jobs are there.
    std::thread workers([&] {
      const std::string jobs = (fs::path(tasks_dir) / "tiles.jobs").string();
      while (!fs::exists(jobs)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      for (int part = 2; part >= 0; --part) assembleTilesPart(jobs, part, 1);
    });
    const MapTaskFiles tasks{tasks_dir, 3, 60};
    const AssembledMap elsewhere = assembleMap(r, config, 1, &tasks);
    workers.join();
    EXPECT_EQ(elsewhere.tiles(), here.tiles()) << tile;
    EXPECT_EQ(elsewhere.tileSeconds().size(), here.tileSeconds().size()) << tile;
    EXPECT_EQ(elsewhere.lo(), here.lo());
    EXPECT_EQ(elsewhere.hi(), here.hi());
    EXPECT_EQ(elsewhere.maxIntensity(), here.maxIntensity());
    const Cloud::Ptr got = elsewhere.cloud();
    ASSERT_EQ(elsewhere.size(), expected->size()) << tile;
    ASSERT_EQ(got->size(), expected->size()) << tile;
    for (size_t i = 0; i < got->size(); ++i) {
      const PointT &a = (*got)[i], &b = (*expected)[i];
      ASSERT_TRUE(a.x == b.x && a.y == b.y && a.z == b.z && a.intensity == b.intensity) << tile << ", point " << i;
    }
    EXPECT_TRUE(fs::is_empty(tasks_dir)) << "the parts' files are left behind";
  }

  // Only part 0 of 2 ever comes: the merge stops and says what is missing.
  std::thread half([&] {
    const std::string jobs = (fs::path(tasks_dir) / "tiles.jobs").string();
    while (!fs::exists(jobs)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    assembleTilesPart(jobs, 0, 1);
    // A jobs file cut short is refused by name.
    const std::string cut = (fs::path(tasks_dir) / "cut.jobs").string();
    fs::copy_file(jobs, cut);
    fs::resize_file(cut, fs::file_size(cut) / 2);
    try {
      assembleTilesPart(cut, 0, 1);
      ADD_FAILURE() << "a jobs file cut in half was read";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("cut.jobs"), std::string::npos) << e.what();
    }
    EXPECT_THROW(assembleTilesPart(jobs, 2, 1), std::invalid_argument);
  });
  const MapTaskFiles slow{tasks_dir, 2, 1.0};
  try {
    assembleMap(r, config, 1, &slow);
    ADD_FAILURE() << "the map was written with a part missing";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("barymap assemble"), std::string::npos) << e.what();
  }
  half.join();
}

// A voxel column whose points need more than map.tile_memory_mb cannot be split further: a
// clear error, not a map with points missing.
TEST(MapAssembly, AColumnBeyondTheTileMemoryIsAnError) {
  MappingResult r;
  Cloud::Ptr mast(new Cloud);
  for (int i = 0; i < 12000; ++i) mast->push_back(PointT(0.05f, 0.05f, 0.1f * static_cast<float>(i) + 0.05f, 1.0f));
  r.scans.push_back(ScanRecord{});
  r.keyframe_scans.push_back(0);
  r.keyframe_map_clouds.push_back(mast);
  MapConfig config;
  config.tile_size = 1;
  config.tile_memory_mb = 1;
  try {
    assembleMap(r, config, 1);
    ADD_FAILURE() << "12,000 voxels in one column fit in 1 MB";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("map.tile_memory_mb"), std::string::npos) << e.what();
  }
  config.tile_memory_mb = 4;
  EXPECT_EQ(assembleMap(r, config, 1).size(), 12000u);
}

// Presets change only the keys they name, to valid values; an unknown one names the choices.
TEST(Config, PresetsSetTheirKeysAndNothingElse) {
  const MappingConfig defaults;
  for (const std::string& name : presetNames()) {
    MappingConfig c;
    applyPreset(c, name);
    validate(c);
    // Undoing the preset's keys with the defaults' values gives the defaults back exactly.
    MappingConfig undone = c;
    for (const std::string& assignment : presetOverrides(name)) {
      const std::string key = assignment.substr(0, assignment.find('='));
      const std::string yaml = toYaml(defaults);
      const std::string leaf = key.substr(key.find('.') + 1) + ": ";
      const auto section = yaml.find(key.substr(0, key.find('.')) + ":\n");
      const auto at = yaml.find("\n  " + leaf, section);
      ASSERT_NE(at, std::string::npos) << key;
      const auto end = yaml.find('\n', at + 1);
      applyOverride(undone, key + "=" + yaml.substr(at + 3 + leaf.size(), end - at - 3 - leaf.size()));
    }
    EXPECT_EQ(toYaml(undone), toYaml(defaults)) << name;
  }
  MappingConfig handheld;
  applyPreset(handheld, "handheld");
  EXPECT_EQ(handheld.motion.max_speed, 3.0);
  MappingConfig vehicle;
  applyPreset(vehicle, "vehicle");
  EXPECT_EQ(vehicle.motion.max_angular_rate_deg, 60.0);
  EXPECT_EQ(vehicle.keyframes.min_distance, 1.0);
  try {
    applyPreset(vehicle, "vehicel");
    ADD_FAILURE() << "an unknown preset was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(did you mean vehicle?)"), std::string::npos) << e.what();
  }
}

TEST(Config, UnknownKeysWrongTypesAndBadValuesNameTheKey) {
  const fs::path dir = scratch("config");
  std::ofstream(dir / "a.yaml") << "registration:\n  max_iteration: 3\n";
  try {
    loadMappingConfig((dir / "a.yaml").string());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("registration.max_iteration"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "b.yaml") << "map:\n  voxel_size: fine\n";
  try {
    loadMappingConfig((dir / "b.yaml").string());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("map.voxel_size"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("wrong type"), std::string::npos) << e.what();
  }
  MappingConfig c;
  applyOverride(c, "registration.method=icp");
  EXPECT_EQ(c.registration.method, RegistrationMethod::Icp);
  applyOverride(c, "backend.mode=paper");
  EXPECT_EQ(c.backend.mode, Mode::Paper);
  EXPECT_NE(toYaml(c).find("  method: icp\n"), std::string::npos);
  EXPECT_NE(toYaml(c).find("  mode: paper\n"), std::string::npos);
  applyOverride(c, "loop_closure.enabled=false");
  EXPECT_FALSE(c.loop_closure.enabled);
  EXPECT_THROW(applyOverride(c, "registration.method=magic"), std::invalid_argument);
  EXPECT_THROW(applyOverride(c, "preprocess.voxel_size=-1"), std::invalid_argument);
  EXPECT_THROW(applyOverride(c, "nonsense"), std::invalid_argument);
  // Issue 12, case 11: every number has a range, named in the error; NaN, infinities and quoted
  // strings are not numbers.
  const std::pair<const char*, const char*> refused[] = {
      {"preprocess.voxel_size=.nan", "'preprocess.voxel_size' must be from 0.001 to 100, got nan"},
      {"gnss.max_gap=-.inf", "'gnss.max_gap' must be from 1e-06"},
      {"variance.rotation_per_translation=0", "'variance.rotation_per_translation' must be from 1e-09"},
      {"preprocess.outlier_neighbors=-5", "'preprocess.outlier_neighbors' must be from 1 to 1000, got -5"},
      {"map.preview_size=30000", "'map.preview_size' must be from 16 to 4096, got 30000"},
      {"registration.step_gate='0.7'", "wrong type"},
      {"registration.transformation_epsilon=-1e-6", "'registration.transformation_epsilon' must be from 0 to 1"},
      {"registration.max_correspondence_fine=3", "must not exceed max_correspondence_coarse"},
  };
  for (const auto& [assignment, says] : refused) {
    MappingConfig fresh;
    try {
      applyOverride(fresh, assignment);
      ADD_FAILURE() << assignment << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << assignment << ": " << e.what();
    }
  }
  // Values round-trip through config_used.yaml.
  MappingConfig precise;
  applyOverride(precise, "preprocess.voxel_size=0.1234567");
  applyOverride(precise, "registration.transformation_epsilon=1.23456789012e-7");
  std::ofstream(dir / "round.yaml") << toYaml(precise);
  const MappingConfig back = loadMappingConfig((dir / "round.yaml").string());
  EXPECT_EQ(back.preprocess.voxel_size, 0.1234567);
  EXPECT_EQ(back.registration.transformation_epsilon, 1.23456789012e-7);
  EXPECT_THROW(loadMappingConfig((dir / "missing.yaml").string()), std::invalid_argument);
}

TEST(ScanSource, NaturalOrderTimesAndEveryFormat) {
  EXPECT_TRUE(naturalLess("scan2.pcd", "scan10.pcd"));
  EXPECT_FALSE(naturalLess("scan10.pcd", "scan2.pcd"));
  EXPECT_TRUE(naturalLess("a_001.bin", "a_1000.bin"));
  const fs::path dir = scratch("formats");
  std::vector<io::PointXYZI> pts;
  for (int k = 0; k < 100; ++k) pts.push_back({0.1f * k, -0.2f * k, 1.5f, static_cast<float>(k)});
  io::writePcdBinary((dir / "scan10.pcd").string(), pts);
  {
    std::ofstream bin(dir / "scan2.bin", std::ios::binary);
    bin.write(reinterpret_cast<const char*>(pts.data()), static_cast<std::streamsize>(pts.size() * 16));
  }
  Cloud ply_cloud;
  for (const auto& p : pts) {
    PointT q;
    q.x = p.x, q.y = p.y, q.z = p.z, q.intensity = p.intensity;
    ply_cloud.push_back(q);
  }
  pcl::io::savePLYFileBinary((dir / "scan3.ply").string(), ply_cloud);
  std::ofstream(dir / "scan11.pcd") << "this is not a point cloud";
  std::ofstream(dir / "scan12.bin") << "12345";  // not a multiple of 16 bytes
  std::ofstream(dir / "notes.txt") << "ignored";
  {
    // A PCD whose header promises more points than the file holds.
    std::ifstream good(dir / "scan10.pcd", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(good)), std::istreambuf_iterator<char>());
    std::ofstream(dir / "cut.pcd", std::ios::binary) << bytes.substr(0, bytes.size() - 400);
    Cloud c;
    std::string why;
    EXPECT_FALSE(readScan((dir / "cut.pcd").string(), c, why));
    EXPECT_NE(why.find("truncated"), std::string::npos) << why;
    fs::remove(dir / "cut.pcd");
  }
  const ScanList list = listScans(dir.string());
  ASSERT_EQ(list.files.size(), 5u);
  EXPECT_EQ(list.files[0].name, "scan2.bin");
  EXPECT_EQ(list.files[1].name, "scan3.ply");
  EXPECT_EQ(list.files[2].name, "scan10.pcd");
  EXPECT_EQ(list.time_source, "none (index * 0.1 s)");
  for (int k = 0; k < 3; ++k) {
    Cloud cloud;
    std::string error;
    ASSERT_TRUE(readScan(list.files[k].path, cloud, error)) << list.files[k].name << ": " << error;
    ASSERT_EQ(cloud.size(), 100u) << list.files[k].name;
    EXPECT_FLOAT_EQ(cloud[37].x, 3.7f);
    EXPECT_FLOAT_EQ(cloud[37].intensity, 37.0f);
  }
  Cloud cloud;
  std::string error;
  EXPECT_FALSE(readScan(list.files[3].path, cloud, error));
  EXPECT_FALSE(error.empty());
  EXPECT_FALSE(readScan(list.files[4].path, cloud, error));
  EXPECT_NE(error.find("multiple of 16"), std::string::npos);
  // times.txt beside the folder is used when it has one line per scan.
  std::ofstream(dir / "times.txt") << "10.0\n10.1\n10.2\n10.3\n10.4\n";
  EXPECT_DOUBLE_EQ(listScans(dir.string()).files[2].time, 10.2);
  EXPECT_THROW(listScans((dir / "nothing").string()), std::runtime_error);
  EXPECT_THROW(listScans(scratch("empty").string()), std::runtime_error);
}

TEST(Keyframes, DistanceOrRotationMakesAKeyframe) {
  KeyframeConfig c;
  c.min_distance = 0.5;
  c.min_rotation_deg = 10;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = 0.49;
  EXPECT_FALSE(isNewKeyframe(T, c));
  T.translation().x() = 0.51;
  EXPECT_TRUE(isNewKeyframe(T, c));
  T.translation().x() = 0.0;
  T.linear() = expSO3(Eigen::Vector3d(0, 0, 9.9 * M_PI / 180));
  EXPECT_FALSE(isNewKeyframe(T, c));
  T.linear() = expSO3(Eigen::Vector3d(0.1 * M_PI / 180, 0, 10.1 * M_PI / 180));
  EXPECT_TRUE(isNewKeyframe(T, c));
}

TEST(LoopCandidates, GridIndexMatchesBruteForce) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-30, 30);
  std::vector<Eigen::Vector3d> pos;
  std::vector<double> travelled;
  LoopCandidateIndex index(5.0);
  for (int k = 0; k < 2000; ++k) {
    pos.emplace_back(u(rng), u(rng), 0.1 * u(rng));
    travelled.push_back(k * 0.5);
    index.insert(k, pos.back(), travelled.back());
  }
  for (int q = 0; q < 2000; q += 37) {
    for (double radius : {2.0, 5.0, 9.0}) {
      const auto got = index.query(pos[q], travelled[q], radius, 20.0, 1000);
      std::vector<std::pair<double, int>> want;
      for (int k = 0; k < 2000; ++k) {
        const double d = (pos[k] - pos[q]).norm();
        if (travelled[q] - travelled[k] >= 20.0 && d <= radius) want.emplace_back(d, k);
      }
      std::sort(want.begin(), want.end());
      ASSERT_EQ(got, want) << "query " << q << " radius " << radius;
    }
  }
  EXPECT_EQ(index.query(pos[1999], travelled[1999], 9.0, 20.0, 3).size(), 3u);
}

// Two simulated scans 1.2 m and 6 degrees apart, registered from starts disturbed by up to 0.5 m
// and 5 degrees, target->source and source->target.
TEST(Registration, SimulatedPairFromDisturbedStartsInBothDirections) {
  sim::LidarSimOptions o;
  o.beams = 32;
  const sim::ProceduralWorld world(o);
  const auto trajectory = sim::simulatedTrajectory(o);
  const Eigen::Isometry3d T_world_a = trajectory[20];
  Eigen::Isometry3d T_world_b =
      T_world_a * makeIsometry(expSO3(Eigen::Vector3d(0, 0, 6 * M_PI / 180)), Eigen::Vector3d(1.2, 0.1, 0.0));
  auto prepare = [&](const Eigen::Isometry3d& T, std::uint32_t seed) { return test::simulatedScan(world, o, T, seed); };
  const RegistrationCloud a = prepare(T_world_a, 1), b = prepare(T_world_b, 2);
  const Eigen::Isometry3d T_a_b = T_world_a.inverse() * T_world_b;
  RegistrationConfig config;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const std::string method : {"gicp", "icp"}) {
    config.method = parseRegistrationMethod(method);
    for (int direction = 0; direction < 2; ++direction) {
      Registration reg(config);
      reg.setTarget(direction == 0 ? a : b);
      const Eigen::Isometry3d truth = direction == 0 ? T_a_b : T_a_b.inverse();
      for (int trial = 0; trial < 4; ++trial) {
        const Eigen::Isometry3d disturbance =
            makeIsometry(expSO3(Eigen::Vector3d(0.02 * u(rng), 0.02 * u(rng), 5 * M_PI / 180 * u(rng))),
                         Eigen::Vector3d(0.5 * u(rng), 0.5 * u(rng), 0.1 * u(rng)));
        const RegistrationResult r =
            reg.align(subsampleCloud(direction == 0 ? b : a, config.max_source_points), truth * disturbance);
        const Eigen::Isometry3d error = truth.inverse() * r.T_target_source;
        EXPECT_TRUE(r.converged);
        EXPECT_LT(error.translation().norm(), method == "gicp" ? 0.05 : 0.15) << method << " direction " << direction;
        EXPECT_LT(logSO3(error.linear()).norm() * 180 / M_PI, method == "gicp" ? 0.3 : 1.0) << method;
        EXPECT_LT(r.fitness, 0.05);
        EXPECT_GT(r.inlier_ratio, 0.8);
      }
    }
  }
}

// The kd-tree searched through FLANN directly finds what pcl::KdTreeFLANN finds, to the bit: the
// same neighbours in the same order at the same squared distances, for k = 1, 20 and 300 and
// within a radius, over a whole cloud and over a subset of it, with points not finite skipped.
TEST(Registration, FlannKdTreeFindsPclsNeighboursToTheBit) {
  sim::LidarSimOptions o;
  const sim::ProceduralWorld world(o);
  Cloud::Ptr cloud(new Cloud(*test::simulatedScan(world, o, sim::simulatedTrajectory(o)[10], 1).points));
  ASSERT_GT(cloud->size(), 3000u);
  PointT nan;
  nan.x = nan.y = nan.z = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < cloud->size(); i += 97) cloud->points.insert(cloud->points.begin() + i, nan);
  cloud->width = static_cast<std::uint32_t>(cloud->size());
  pcl::IndicesPtr every_third(new pcl::Indices);
  for (size_t i = 0; i < cloud->size(); i += 3) every_third->push_back(static_cast<int>(i));
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.3f);
  std::vector<PointT> queries;
  for (size_t i = 1; i < cloud->size(); i += 7) {
    if (!std::isfinite((*cloud)[i].x)) continue;
    PointT q = (*cloud)[i];
    if (queries.size() % 5 == 0)
      q.x += 40.0f;  // far from every point
    else if (queries.size() % 5 != 1)
      q.x += noise(rng), q.y += noise(rng), q.z += noise(rng);  // else on a point
    queries.push_back(q);
  }
  int on_a_point = 0;
  for (const pcl::IndicesConstPtr& indices : {pcl::IndicesConstPtr(), pcl::IndicesConstPtr(every_third)}) {
    pcl::KdTreeFLANN<PointT> theirs;
    theirs.setInputCloud(cloud, indices);
    detail::FlannKdTree ours;
    ours.setInputCloud(cloud, indices);
    pcl::Indices a, b;
    std::vector<float> da, db;
    for (const PointT& q : queries) {
      for (const int k : {1, 20, 300}) {  // 300: beyond the size where FLANN keeps a heap
        ASSERT_EQ(ours.nearestKSearch(q, k, a, da), theirs.nearestKSearch(q, k, b, db));
        ASSERT_EQ(a, b);
        ASSERT_EQ(da, db);
      }
      ours.nearestKSearch(q, 1, a, da);
      on_a_point += da[0] == 0.0f;
      ASSERT_EQ(ours.radiusSearch(q, 0.6, a, da), theirs.radiusSearch(q, 0.6, b, db));
      ASSERT_EQ(a, b);
      ASSERT_EQ(da, db);
    }
  }
  EXPECT_GT(on_a_point, static_cast<int>(queries.size() / 5));  // a query on a point finds it
}

// The GICP that shares its per-point work with the helper thread is PCL's own to the bit: the same
// transformation, iterations and convergence as pcl::GeneralizedIterativeClosestPoint, set up alike,
// from starts near and far, on one thread and on two, searching the target with its own kd-tree.
TEST(Registration, SharedGicpIsPclsGicpToTheBit) {
  sim::LidarSimOptions o;
  o.beams = 32;
  const sim::ProceduralWorld world(o);
  const auto trajectory = sim::simulatedTrajectory(o);
  auto prepare = [&](const Eigen::Isometry3d& T, std::uint32_t seed) { return test::simulatedScan(world, o, T, seed); };
  const Eigen::Isometry3d T_world_a = trajectory[20];
  const Eigen::Isometry3d T_world_b =
      T_world_a * makeIsometry(expSO3(Eigen::Vector3d(0, 0, 6 * M_PI / 180)), Eigen::Vector3d(1.2, 0.1, 0.0));
  const RegistrationCloud target = prepare(T_world_a, 1), full = prepare(T_world_b, 2);
  const Eigen::Isometry3d truth = T_world_a.inverse() * T_world_b;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  pcl::search::KdTree<PointT>::Ptr tree(new pcl::search::KdTree<PointT>), none(new pcl::search::KdTree<PointT>);
  tree->setInputCloud(target.points);
  detail::FlannKdTree::Ptr flann_tree(new detail::FlannKdTree);
  flann_tree->setInputCloud(target.points);
  auto setUp = [&](auto& gicp, const RegistrationCloud& source, const pcl::search::KdTree<PointT>::Ptr& search) {
    gicp.setCorrespondenceRandomness(20);
    gicp.setMaximumIterations(50);
    gicp.setTransformationEpsilon(1e-6);
    gicp.setInputTarget(target.points);
    gicp.setSearchMethodTarget(search, true);
    gicp.setTargetCovariances(target.covariances);
    gicp.setInputSource(source.points);
    gicp.setSourceCovariances(source.covariances);
    gicp.setSearchMethodSource(none, true);
  };
  int compared = 0, accurate = 0;
  for (const RegistrationCloud& source : {subsampleCloud(full, 700), full}) {
    ASSERT_GT(source.points->size(), 600u);
    for (int trial = 0; trial < 4; ++trial) {
      const double far = trial == 3 ? 4.0 : 1.0;
      const Eigen::Isometry3d start =
          truth * makeIsometry(expSO3(Eigen::Vector3d(0.02 * u(rng), 0.02 * u(rng), 0.1 * far * u(rng))),
                               Eigen::Vector3d(0.5 * far * u(rng), 0.5 * far * u(rng), 0.1 * u(rng)));
      for (const double distance : {1.5, 0.5}) {
        pcl::GeneralizedIterativeClosestPoint<PointT, PointT> pcl_gicp;
        setUp(pcl_gicp, source, tree);
        pcl_gicp.setMaxCorrespondenceDistance(distance);
        Cloud aligned;
        pcl_gicp.align(aligned, start.matrix().cast<float>());
        for (const bool two : {false, true}) {
          detail::ParallelGicp shared;
          setUp(shared, source, flann_tree);
          shared.setTwoThreads(two);
          shared.setMaxCorrespondenceDistance(distance);
          shared.align(aligned, start.matrix().cast<float>());
          EXPECT_EQ(shared.hasConverged(), pcl_gicp.hasConverged());
          for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c)
              ASSERT_EQ(shared.getFinalTransformation()(r, c), pcl_gicp.getFinalTransformation()(r, c))
                  << "entry " << r << "," << c << " two threads " << two << " trial " << trial;
          ++compared;
        }
        const Eigen::Isometry3d result(pcl_gicp.getFinalTransformation().cast<double>());
        if ((truth.inverse() * result).translation().norm() < 0.05) ++accurate;
      }
    }
  }
  EXPECT_EQ(compared, 32);
  EXPECT_GE(accurate, 8);  // the comparison is of registrations that work, not only of failures
}

// Real pairs with reference transforms (read from ../shared, never committed).
TEST(Registration, RealPairsAgreeWithTheirReferenceTransforms) {
  const std::string dir = std::string(BARYMAP_SHARED_DIR) + "/data/lidar/pairs/";
  if (!fs::exists(dir + "small_gicp_source.ply")) GTEST_SKIP() << "shared real scan pairs not found in " << dir;
  auto readMatrix = [](const std::string& path) {
    std::ifstream in(path);
    Eigen::Matrix4d M;
    for (int k = 0; k < 16; ++k) in >> M(k / 4, k % 4);
    Eigen::Isometry3d T;
    T.matrix() = M;
    return T;
  };
  struct Pair {
    std::string source, target, reference;
  };
  for (const Pair& p : {Pair{"small_gicp_source.ply", "small_gicp_target.ply", "small_gicp_T_target_source.txt"},
                        Pair{"fast_gicp_251371071.pcd", "fast_gicp_251370668.pcd", "fast_gicp_relative.txt"}}) {
    Cloud source, target;
    std::string error;
    ASSERT_TRUE(readScan(dir + p.source, source, error)) << error;
    ASSERT_TRUE(readScan(dir + p.target, target, error)) << error;
    RegistrationConfig config;
    Registration reg(config);
    reg.setTarget(prepareCloud(voxelDownsample(target, 0.25), 20));
    const Eigen::Isometry3d reference = readMatrix(dir + p.reference);
    for (const Eigen::Isometry3d& start : {Eigen::Isometry3d(Eigen::Isometry3d::Identity()), reference}) {
      const RegistrationResult r =
          reg.align(subsampleCloud(prepareCloud(voxelDownsample(source, 0.25), 20), 3000), start);
      const Eigen::Isometry3d error = reference.inverse() * r.T_target_source;
      EXPECT_LT(error.translation().norm(), 0.1) << p.source;
      EXPECT_LT(logSO3(error.linear()).norm() * 180 / M_PI, 0.5) << p.source;
    }
  }
}

}  // namespace
}  // namespace barymap::frontend
