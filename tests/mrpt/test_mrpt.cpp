// MRPT 2.5 integration: a rawlog written with MRPT's own API from simulated scans maps to the same
// poses as the folder; map.simplemap loads in MRPT with one entry per keyframe at the optimised
// poses; graphs convert both ways, and MRPT's own chi2 of a converted graph is barymap's objective.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/scan_readers.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/mrpt/conversions.hpp>
#include <barymap/mrpt/rawlog_source.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <pcl/io/pcd_io.h>  // before MRPT's point maps (they use PCL's PCD I/O once PCL is seen)

#include <mrpt/io/CFileGZOutputStream.h>
#include <mrpt/maps/CPointsMapXYZI.h>
#include <mrpt/maps/CSimpleMap.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CObservation3DRangeScan.h>
#include <mrpt/obs/CObservationOdometry.h>
#include <mrpt/obs/CObservationPointCloud.h>
#include <mrpt/obs/CObservationVelodyneScan.h>
#include <mrpt/obs/CRawlog.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/serialization/CArchive.h>
#include <mrpt/system/datetime.h>
#include <yaml-cpp/yaml.h>

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

namespace {

namespace fs = std::filesystem;
using barymap::test::maxPoseDifference;
using barymap::test::run;
using barymap::test::slurp;

// A simulated sequence's scans as CObservationPointCloud ("lidar", CPointsMapXYZI) at their times,
// with odometry observations between them; in sensory frames (with empty action collections, the
// classic format) when `frames`, else as bare observations. `decoy`: one cloud of sensor "other".
void writeRawlog(const fs::path& seq, const fs::path& path, bool frames, bool decoy) {
  const barymap::test::SequenceFiles files = barymap::test::sequenceFiles(seq);
  const std::vector<fs::path>& scans = files.scans;
  const std::vector<double>& times = files.times;
  ASSERT_EQ(scans.size(), times.size());
  mrpt::io::CFileGZOutputStream file(path.string());
  auto out = mrpt::serialization::archiveFrom(file);
  for (size_t k = 0; k < scans.size(); ++k) {
    const auto points = barymap::io::readPcd(scans[k].string());
    auto cloud = mrpt::maps::CPointsMapXYZI::Create();
    cloud->reserve(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      cloud->insertPointFast(points[i].x, points[i].y, points[i].z);
      cloud->setPointIntensity(i, points[i].intensity);
    }
    auto obs = mrpt::obs::CObservationPointCloud::Create();
    obs->pointcloud = cloud;
    obs->sensorLabel = "lidar";
    obs->timestamp = mrpt::Clock::fromDouble(times[k]);
    auto odometry = mrpt::obs::CObservationOdometry::Create();
    odometry->sensorLabel = "wheels";
    odometry->timestamp = obs->timestamp;
    if (frames) {
      mrpt::obs::CActionCollection actions;
      mrpt::obs::CSensoryFrame frame;
      frame.insert(obs);
      frame.insert(odometry);
      out << actions << frame;
    } else {
      out << *odometry << *obs;
    }
    if (decoy && k == 3) {
      auto other = mrpt::obs::CObservationPointCloud::Create(*obs);
      other->sensorLabel = "other";
      out << *other;
    }
  }
}

TEST(Mrpt, RawlogMapsToTheFolderPosesAndTheSimpleMapLoadsInMrpt) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_mrpt_rawlog";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 4 --quiet", dir / "sim.log"), 0);
  writeRawlog(dir / "seq", dir / "seq.rawlog", false, true);
  const std::string rawlog = (dir / "seq.rawlog").string();

  // Two 3D sensors: --sensor-label is needed, and the errors list the sensors with their classes.
  EXPECT_EQ(run("map " + rawlog + " -o " + (dir / "x").string(), dir / "two.log"), 2);
  EXPECT_NE(slurp(dir / "two.log").find("lidar [CObservationPointCloud, 150]"), std::string::npos)
      << slurp(dir / "two.log");
  EXPECT_NE(slurp(dir / "two.log").find("other [CObservationPointCloud, 1]"), std::string::npos)
      << slurp(dir / "two.log");
  EXPECT_EQ(run("map " + rawlog + " -o " + (dir / "x").string() + " --sensor-label wheels", dir / "wheels.log"), 2);
  EXPECT_NE(slurp(dir / "wheels.log").find("that barymap can read"), std::string::npos) << slurp(dir / "wheels.log");

  ASSERT_EQ(run("map " + rawlog + " --sensor-label lidar --simplemap -o " + (dir / "rawlog_out").string() + " --quiet",
                dir / "rawlog.log"),
            0)
      << slurp(dir / "rawlog.log");
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "dir_out").string() + " --quiet",
                dir / "dir.log"),
            0);
  EXPECT_LT(maxPoseDifference(dir / "rawlog_out" / "poses_kitti.txt", dir / "dir_out" / "poses_kitti.txt"), 1e-9);

  // The simple map, loaded by MRPT: one entry per keyframe, at the optimised keyframe poses
  // (graph.g2o), each with the keyframe's cloud as a CObservationPointCloud.
  mrpt::maps::CSimpleMap map;
  ASSERT_TRUE(map.loadFromFile((dir / "rawlog_out" / "map.simplemap").string()));
  const barymap::io::LoadedGraph graph = barymap::io::readGraph((dir / "rawlog_out" / "graph.g2o").string());
  ASSERT_EQ(static_cast<int>(map.size()), graph.graph.numNodes());
  const YAML::Node report = YAML::LoadFile((dir / "rawlog_out" / "report.json").string());
  EXPECT_EQ(static_cast<int>(map.size()), report["keyframes"].as<int>());
  double worst = 0.0;
  size_t points = 0;
  for (size_t k = 0; k < map.size(); ++k) {
    const auto [pose, frame] = map.get(k);
    const Eigen::Isometry3d T = barymap::mrpt::fromMrpt(pose->getMeanVal());
    worst = std::max(worst, (T.translation() - graph.graph.nodes()[k].T_world_node.translation()).norm());
    ASSERT_EQ(frame->size(), 1u);
    const auto cloud = frame->getObservationByClass<mrpt::obs::CObservationPointCloud>();
    ASSERT_TRUE(cloud);
    points += cloud->pointcloud->size();
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(points, 10000u);
  fs::remove_all(dir);
}

// The classic format (action collections and sensory frames) reads the same.
TEST(Mrpt, SensoryFrameRawlogReadsAsBareObservations) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_mrpt_frames";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 6 --seed 4 --quiet", dir / "sim.log"), 0);
  writeRawlog(dir / "seq", dir / "frames.rawlog", true, false);
  writeRawlog(dir / "seq", dir / "bare.rawlog", false, false);
  const barymap::mrpt::RawlogScanSource frames((dir / "frames.rawlog").string());
  const barymap::mrpt::RawlogScanSource bare((dir / "bare.rawlog").string());
  ASSERT_EQ(frames.scans().files.size(), 6u);
  ASSERT_EQ(bare.scans().files.size(), 6u);
  EXPECT_EQ(frames.sensorLabel(), "lidar");
  const barymap::test::SequenceFiles files = barymap::test::sequenceFiles(dir / "seq");
  for (size_t k = 0; k < 6; ++k) {
    barymap::frontend::Cloud a, b;
    std::string error;
    ASSERT_TRUE(frames.read(k, a, error, nullptr)) << error;
    ASSERT_TRUE(bare.read(k, b, error, nullptr)) << error;
    const auto want = barymap::io::readPcd(files.scans[k].string());
    ASSERT_EQ(a.size(), want.size());
    ASSERT_EQ(b.size(), want.size());
    for (size_t i = 0; i < want.size(); i += 101) {
      EXPECT_EQ(a[i].x, want[i].x);
      EXPECT_EQ(b[i].z, want[i].z);
      EXPECT_EQ(a[i].intensity, want[i].intensity);
    }
    EXPECT_EQ(frames.scans().files[k].time, files.times[k]);
  }
  fs::remove_all(dir);
}

// A VLP-16 sweep of raw packets inside a 10 m sphere, on a mast 1.5 m up (sensorPose), and a
// depth camera facing a wall 4 m away: read from a rawlog as points in the vehicle frame by MRPT's
// own unprojection, the Velodyne with per-point time across its packets.
TEST(Mrpt, VelodynePacketsAndDepthImagesBecomePoints) {
  const fs::path path = barymap::test::scratchDir() / "barymap_mrpt_sensors.rawlog";
  const int packets = 75;  // 0.1 s of a VLP-16 at 10 Hz, about 270 degrees
  {
    mrpt::io::CFileGZOutputStream file(path.string());
    auto out = mrpt::serialization::archiveFrom(file);
    mrpt::obs::CObservationVelodyneScan velodyne;
    velodyne.sensorLabel = "vlp16";
    velodyne.timestamp = mrpt::Clock::fromDouble(1700000000.0);
    velodyne.sensorPose = mrpt::poses::CPose3D(0, 0, 1.5, 0, 0, 0);
    velodyne.calibration = mrpt::obs::VelodyneCalibration::LoadDefaultCalibration("VLP16");
    ASSERT_FALSE(velodyne.calibration.empty());
    for (int k = 0; k < packets; ++k) {
      std::array<std::uint8_t, 1206> raw{};
      for (int b = 0; b < 12; ++b) {
        std::uint8_t* block = raw.data() + 100 * b;
        const std::uint16_t header = 0xEEFF, rotation = static_cast<std::uint16_t>((k * 12 + b) * 40 % 36000);
        std::memcpy(block, &header, 2);
        std::memcpy(block + 2, &rotation, 2);
        for (int l = 0; l < 32; ++l) {
          const std::uint16_t distance = 5000;  // 2 mm units: 10 m
          std::memcpy(block + 4 + 3 * l, &distance, 2);
          block[4 + 3 * l + 2] = static_cast<std::uint8_t>(10 + l);
        }
      }
      const std::uint32_t gps = static_cast<std::uint32_t>(k * 1330);  // microseconds past the hour
      std::memcpy(raw.data() + 1200, &gps, 4);
      raw[1204] = 0x37;  // strongest return
      raw[1205] = 0x22;  // VLP-16
      mrpt::obs::CObservationVelodyneScan::TVelodyneRawPacket packet;
      std::memcpy(&packet, raw.data(), sizeof packet);
      velodyne.scan_packets.push_back(packet);
    }
    out << velodyne;
    mrpt::obs::CObservation3DRangeScan depth;
    depth.sensorLabel = "depth";
    depth.timestamp = mrpt::Clock::fromDouble(1700000000.5);
    depth.hasRangeImage = true;
    depth.range_is_depth = true;
    depth.rangeUnits = 0.001f;
    depth.rangeImage_setSize(48, 64);
    depth.rangeImage.fill(4000);  // 4 m depth everywhere
    depth.cameraParams.ncols = 64, depth.cameraParams.nrows = 48;
    depth.cameraParams.fx(50), depth.cameraParams.fy(50), depth.cameraParams.cx(32), depth.cameraParams.cy(24);
    depth.sensorPose = mrpt::poses::CPose3D(0.2, 0, 1.0, 0, 0, 0);
    out << depth;
  }
  const barymap::mrpt::RawlogScanSource velodyne(path.string(), "vlp16");
  ASSERT_EQ(velodyne.scans().files.size(), 1u);
  barymap::frontend::Cloud cloud;
  std::string error;
  std::vector<double> time;
  ASSERT_TRUE(velodyne.read(0, cloud, error, &time)) << error;
  EXPECT_GE(cloud.size(), static_cast<size_t>(packets * 12 * 16));  // a firing of 16 lasers per block at least
  double worst = 0.0;
  for (const auto& p : cloud) worst = std::max(worst, std::abs(std::hypot(p.x, p.y, p.z - 1.5) - 10.0));
  EXPECT_LT(worst, 0.1) << "every return 10 m from the sensor, 1.5 m above the vehicle frame";
  ASSERT_EQ(time.size(), cloud.size());
  const auto [lo, hi] = std::minmax_element(time.begin(), time.end());
  EXPECT_EQ(*lo, 0.0);
  EXPECT_NEAR(*hi, (packets - 1) * 1.33e-3, 2e-3) << "the packets span the sweep";

  const barymap::mrpt::RawlogScanSource depth(path.string(), "depth");
  ASSERT_TRUE(depth.read(0, cloud, error, nullptr)) << error;
  EXPECT_EQ(cloud.size(), 48u * 64u);
  // MRPT's camera frame looks along +x of the vehicle once sensorPose is applied: a wall at x = 4.2.
  double wall = 0.0;
  for (const auto& p : cloud) wall = std::max(wall, std::abs(p.x - 4.2));
  EXPECT_LT(wall, 1e-3);
  EXPECT_EQ(depth.scans().files[0].time, 1700000000.5);
  fs::remove(path);
}

// Rawlogs as MRPT's own tests and tools leave them: a lone CSensoryFrame (no actions before it)
// holding a depth camera with its intensity image, and a whole CRawlog stored as one object.
// Whatever CRawlog loads, barymap lists, and reads where it is 3D.
TEST(Mrpt, ALoneSensoryFrameAndAWholeCRawlogAreRead) {
  mrpt::obs::CObservation3DRangeScan::Ptr depth = mrpt::obs::CObservation3DRangeScan::Create();
  depth->sensorLabel = "KINECT";
  depth->timestamp = mrpt::Clock::fromDouble(1700000001.0);
  depth->hasRangeImage = true;
  depth->range_is_depth = true;
  depth->rangeUnits = 0.001f;
  depth->rangeImage_setSize(24, 32);
  depth->rangeImage.fill(3000);  // a wall 3 m ahead
  depth->hasIntensityImage = true;
  depth->intensityImage = mrpt::img::CImage(32, 24, mrpt::img::CH_GRAY);
  depth->cameraParams.ncols = 32, depth->cameraParams.nrows = 24;
  depth->cameraParams.fx(25), depth->cameraParams.fy(25), depth->cameraParams.cx(16), depth->cameraParams.cy(12);
  const fs::path lone = barymap::test::scratchDir() / "barymap_mrpt_lone_frame.rawlog";
  const fs::path whole = barymap::test::scratchDir() / "barymap_mrpt_whole.rawlog";
  {
    mrpt::obs::CSensoryFrame frame;
    frame.insert(depth);
    mrpt::io::CFileGZOutputStream file(lone.string());
    auto out = mrpt::serialization::archiveFrom(file);
    out << frame;
  }
  {
    mrpt::obs::CRawlog rawlog;
    mrpt::obs::CSensoryFrame frame;
    frame.insert(depth);
    rawlog.insert(frame);
    auto second = mrpt::obs::CObservation3DRangeScan::Create(*depth);
    second->timestamp = mrpt::Clock::fromDouble(1700000002.0);
    rawlog.insert(second);
    mrpt::io::CFileGZOutputStream file(whole.string());
    auto out = mrpt::serialization::archiveFrom(file);
    out << rawlog;
  }
  const auto sensors = barymap::mrpt::rawlogSensors(lone.string());
  ASSERT_EQ(sensors.size(), 1u);
  EXPECT_EQ(sensors[0].label, "KINECT");
  EXPECT_EQ(sensors[0].type, "CObservation3DRangeScan");
  EXPECT_TRUE(sensors[0].supported);
  for (const fs::path& p : {lone, whole}) {
    const barymap::mrpt::RawlogScanSource source(p.string());
    ASSERT_EQ(source.scans().files.size(), p == lone ? 1u : 2u) << p;
    barymap::frontend::Cloud cloud;
    std::string error;
    ASSERT_TRUE(source.read(source.scans().files.size() - 1, cloud, error, nullptr)) << error;
    EXPECT_EQ(cloud.size(), 24u * 32u);
    double wall = 0.0;  // the camera looks along +x once its (identity) sensorPose is applied
    for (const auto& q : cloud) wall = std::max(wall, std::abs(q.x - 3.0));
    EXPECT_LT(wall, 1e-3) << p;
  }
  EXPECT_EQ(barymap::mrpt::RawlogScanSource(whole.string()).scans().files[1].time, 1700000002.0);
  fs::remove(lone);
  fs::remove(whole);
}

// Graphs both ways: poses and ids kept; the information converted so that MRPT's own chi2 of
// the graph equals twice barymap's objective (0.5 chi2) on perturbed poses, to first order.
TEST(Mrpt, GraphConversionKeepsPosesAndTheObjective) {
  barymap::sim::PoseGraphSimOptions o;
  o.num_poses = 200;
  o.sigma_rotation = 0.01;
  o.sigma_translation = 0.05;
  const auto sim = barymap::sim::simulatePoseGraph(o);
  // Anisotropic, correlated information: the conversion must carry its structure.
  barymap::backend::PoseGraph graph;
  for (const barymap::backend::Node& n : sim.graph.nodes()) graph.addNode(n.id + 7, n.T_world_node);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (const barymap::backend::Edge& e : sim.graph.edges()) {
    barymap::backend::Matrix6d A = barymap::backend::Matrix6d::Identity();
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) A(r, c) += u(rng);
    const barymap::backend::Matrix6d info = A * A.transpose() * 400.0 + barymap::backend::Matrix6d::Identity();
    graph.addEdge(graph.nodes()[e.from].id, graph.nodes()[e.to].id, e.T_from_to, info);
  }
  const mrpt::graphs::CNetworkOfPoses3DInf network = barymap::mrpt::toMrpt(graph);
  EXPECT_EQ(network.nodes.size(), 200u);
  EXPECT_EQ(network.edges.size(), static_cast<size_t>(graph.numEdges()));
  EXPECT_EQ(network.root, 7u);
  const double ours = 2.0 * barymap::backend::objective(graph, graph.poses());
  const double theirs = network.chi2();
  EXPECT_NEAR(theirs / ours, 1.0, 0.002) << "MRPT chi2 " << theirs << ", barymap 2x objective " << ours;

  const barymap::backend::PoseGraph back = barymap::mrpt::fromMrpt(network);
  ASSERT_EQ(back.numNodes(), graph.numNodes());
  ASSERT_EQ(back.numEdges(), graph.numEdges());
  EXPECT_EQ(back.nodes()[0].id, 7);
  double pose_error = 0.0, info_error = 0.0;
  for (int k = 0; k < graph.numNodes(); ++k) {
    const int j = back.indexOf(graph.nodes()[k].id);
    pose_error =
        std::max(pose_error, (back.nodes()[j].T_world_node.matrix() - graph.nodes()[k].T_world_node.matrix()).norm());
  }
  for (const barymap::backend::Edge& e : back.edges()) {
    const auto from = back.nodes()[e.from].id, to = back.nodes()[e.to].id;
    for (const barymap::backend::Edge& f : graph.edges())
      if (graph.nodes()[f.from].id == from && graph.nodes()[f.to].id == to)
        info_error = std::max(info_error, (e.information - f.information).norm() / f.information.norm());
  }
  EXPECT_LT(pose_error, 1e-9);
  EXPECT_LT(info_error, 1e-6);
  // A graph without information gets the identity.
  mrpt::graphs::CNetworkOfPoses3D plain;
  plain.nodes[0] = mrpt::poses::CPose3D();
  plain.nodes[1] = mrpt::poses::CPose3D(1, 0, 0, 0.1, 0, 0);
  plain.insertEdge(0, 1, mrpt::poses::CPose3D(1, 0, 0, 0.1, 0, 0));
  const barymap::backend::PoseGraph p = barymap::mrpt::fromMrpt(plain);
  EXPECT_EQ(p.numEdges(), 1);
  EXPECT_TRUE(p.edges()[0].information.isIdentity());
  EXPECT_NEAR(std::atan2(p.nodes()[1].T_world_node.linear()(1, 0), p.nodes()[1].T_world_node.linear()(0, 0)), 0.1,
              1e-12);
}

}  // namespace
