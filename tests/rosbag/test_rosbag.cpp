// ROS 1 bags end to end: a simulated sequence written as a bag with rosbag_storage itself
// (PointCloud2 with per-point time where the scans have it, NavSatFix from the GNSS CSV) maps to
// the same poses as the folder it was made from; topic errors name the topics that exist.
#include <barymap/backend/metrics.hpp>
#include <barymap/io/scan_readers.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/rosbag/bag_source.hpp>

#include <rosbag/bag.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>
#include <yaml-cpp/yaml.h>

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <tuple>

// A Livox CustomMsg as ROS 1 serializes it, written by rosbag_storage from its bytes (the
// driver's headers are not in Debian): the type's name and definition as livox_ros_driver has them.
namespace barymap::test {
struct LivoxCustomMsg {
  std::vector<std::uint8_t> bytes;
};
}  // namespace barymap::test
namespace ros::message_traits {
template <>
struct MD5Sum<barymap::test::LivoxCustomMsg> {
  static const char* value() { return "e4d6829bdfe657cb6c21a746c86b21a6"; }
  static const char* value(const barymap::test::LivoxCustomMsg&) { return value(); }
};
template <>
struct DataType<barymap::test::LivoxCustomMsg> {
  static const char* value() { return "livox_ros_driver/CustomMsg"; }
  static const char* value(const barymap::test::LivoxCustomMsg&) { return value(); }
};
template <>
struct Definition<barymap::test::LivoxCustomMsg> {
  static const char* value() {
    return "Header header\nuint64 timebase\nuint32 point_num\nuint8 lidar_id\nuint8[3] rsvd\nCustomPoint[] points\n";
  }
  static const char* value(const barymap::test::LivoxCustomMsg&) { return value(); }
};
}  // namespace ros::message_traits
namespace ros::serialization {
template <>
struct Serializer<barymap::test::LivoxCustomMsg> {
  template <typename Stream>
  static void write(Stream& stream, const barymap::test::LivoxCustomMsg& m) {
    std::memcpy(stream.advance(static_cast<std::uint32_t>(m.bytes.size())), m.bytes.data(), m.bytes.size());
  }
  static std::uint32_t serializedLength(const barymap::test::LivoxCustomMsg& m) {
    return static_cast<std::uint32_t>(m.bytes.size());
  }
};
}  // namespace ros::serialization

namespace {

namespace fs = std::filesystem;

using barymap::test::maxPoseDifference;
using barymap::test::run;
using barymap::test::slurp;

ros::Time stamp(double seconds) {
  auto whole = static_cast<std::uint32_t>(std::floor(seconds));
  auto nsec = std::llround((seconds - whole) * 1e9);
  if (nsec >= 1000000000) ++whole, nsec -= 1000000000;
  return ros::Time(whole, static_cast<std::uint32_t>(nsec));
}

sensor_msgs::PointField field(const std::string& name, std::uint32_t offset, std::uint8_t type) {
  sensor_msgs::PointField f;
  f.name = name, f.offset = offset, f.datatype = type, f.count = 1;
  return f;
}

// The folder of a simulated sequence as a bag: /points (the scans, x y z intensity float32 and t
// float64 when they have per-point time), /fix (NavSatFix from gnss.csv), and /decoy (another
// PointCloud2 topic, one message) when `decoy`.
void writeBag(const fs::path& seq, const fs::path& bag_path, bool decoy) {
  const barymap::test::SequenceFiles files = barymap::test::sequenceFiles(seq);
  const std::vector<fs::path>& scans = files.scans;
  const std::vector<double>& times = files.times;
  ASSERT_EQ(scans.size(), times.size());
  rosbag::Bag bag(bag_path.string(), rosbag::bagmode::Write);
  for (size_t k = 0; k < scans.size(); ++k) {
    std::vector<double> t;
    const auto points = barymap::io::readPcd(scans[k].string(), &t);
    sensor_msgs::PointCloud2 m;
    m.header.stamp = stamp(times[k]);
    m.header.frame_id = "lidar";
    m.height = 1, m.width = static_cast<std::uint32_t>(points.size());
    m.fields = {field("x", 0, sensor_msgs::PointField::FLOAT32), field("y", 4, sensor_msgs::PointField::FLOAT32),
                field("z", 8, sensor_msgs::PointField::FLOAT32),
                field("intensity", 12, sensor_msgs::PointField::FLOAT32)};
    m.point_step = 16;
    if (!t.empty()) m.fields.push_back(field("t", 16, sensor_msgs::PointField::FLOAT64)), m.point_step = 24;
    m.row_step = m.point_step * m.width;
    m.is_dense = false;
    m.data.resize(m.row_step);
    for (size_t i = 0; i < points.size(); ++i) {
      std::memcpy(&m.data[i * m.point_step], &points[i], 16);
      if (!t.empty()) std::memcpy(&m.data[i * m.point_step + 16], &t[i], 8);
    }
    bag.write("/points", m.header.stamp, m);
    if (decoy && k == 0) bag.write("/decoy", m.header.stamp, m);
  }
  std::ifstream csv(seq / "gnss.csv");
  std::string line;
  std::getline(csv, line);  // header
  while (std::getline(csv, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream in(line);
    double t, lat, lon, alt, sh, sv;
    in >> t >> lat >> lon >> alt >> sh >> sv;
    sensor_msgs::NavSatFix fix;
    fix.header.stamp = stamp(t);
    fix.status.status = sensor_msgs::NavSatStatus::STATUS_FIX;
    fix.latitude = lat, fix.longitude = lon, fix.altitude = alt;
    fix.position_covariance = {sh * sh, 0, 0, 0, sh * sh, 0, 0, 0, sv * sv};
    fix.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN;
    bag.write("/fix", fix.header.stamp, fix);
  }
}

TEST(RosBag, MapsToTheSamePosesAsTheFolderAndNavSatFixStandsInForTheCsv) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag_town";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 9 --quiet", dir / "sim.log"), 0);
  writeBag(dir / "seq", dir / "seq.bag", true);
  const std::string bag = (dir / "seq.bag").string();

  // Two PointCloud2 topics: --topic is needed, and every error names the topics there are.
  EXPECT_EQ(run("map " + bag + " -o " + (dir / "x").string(), dir / "two.log"), 2);
  EXPECT_NE(slurp(dir / "two.log").find("several sensor_msgs/PointCloud2 topics (/decoy (1), /points (150))"),
            std::string::npos)
      << slurp(dir / "two.log");
  EXPECT_EQ(run("map " + bag + " -o " + (dir / "x").string() + " --topic /pionts", dir / "typo.log"), 2);
  EXPECT_NE(slurp(dir / "typo.log").find("/points (150)"), std::string::npos) << slurp(dir / "typo.log");
  EXPECT_FALSE(fs::exists(dir / "x" / "report.json"));

  ASSERT_EQ(run("map " + bag + " --topic /points -o " + (dir / "bag_out").string() + " --quiet --gnss-topic /fix",
                dir / "bag.log"),
            0)
      << slurp(dir / "bag.log");
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "dir_out").string() + " --quiet --gnss " +
                    (dir / "seq" / "gnss.csv").string(),
                dir / "dir.log"),
            0)
      << slurp(dir / "dir.log");
  EXPECT_LT(maxPoseDifference(dir / "bag_out" / "poses_kitti.txt", dir / "dir_out" / "poses_kitti.txt"), 1e-9);
  const YAML::Node a = YAML::LoadFile((dir / "bag_out" / "georef.yaml").string());
  const YAML::Node b = YAML::LoadFile((dir / "dir_out" / "georef.yaml").string());
  EXPECT_EQ(a["origin"]["lat"].as<double>(), b["origin"]["lat"].as<double>());
  const YAML::Node report = YAML::LoadFile((dir / "bag_out" / "report.json").string());
  EXPECT_EQ(report["scans"].as<int>(), 150);
  EXPECT_EQ(report["gnss_fixes_matched"].as<int>(),
            YAML::LoadFile((dir / "dir_out" / "report.json").string())["gnss_fixes_matched"].as<int>());

  // The library: topics and their types.
  const auto topics = barymap::rosbag::bagTopics(bag);
  ASSERT_EQ(topics.size(), 3u);
  EXPECT_EQ(topics[2].name, "/points");
  EXPECT_EQ(topics[2].type, "sensor_msgs/PointCloud2");
  EXPECT_EQ(topics[2].messages, 150u);
  EXPECT_THROW(barymap::rosbag::BagScanSource((dir / "seq" / "times.txt").string()), std::runtime_error);
  fs::remove_all(dir);
}

// Per-point time travels in the PointCloud2 (field t): the bag's scans are deskewed as the
// folder's are, to the same poses.
TEST(RosBag, PerPointTimeIsReadAndDeskews) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag_sweep";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --route drive --scans 30 --spacing 7 --sweep 0.1 --quiet",
                dir / "sim.log"),
            0);
  writeBag(dir / "seq", dir / "seq.bag", false);
  // A bag is read in order: chunks are not used, with a warning, and the run is the one pass.
  ASSERT_EQ(run("map " + (dir / "seq.bag").string() + " -o " + (dir / "bag_out").string() +
                    " --quiet --allow-degraded --set scale.chunk_scans=20",
                dir / "bag.log"),
            0)
      << slurp(dir / "bag.log");
  ASSERT_EQ(
      run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "dir_out").string() + " --quiet --allow-degraded",
          dir / "dir.log"),
      0);
  const YAML::Node report = YAML::LoadFile((dir / "bag_out" / "report.json").string());
  EXPECT_EQ(report["deskewed_scans"].as<int>(), 30);
  EXPECT_EQ(report["chunks"].as<int>(), 1);
  bool warned = false;
  for (const auto& w : report["warnings"]) warned |= w.as<std::string>().find("scale.chunk_scans is not used") == 0;
  EXPECT_TRUE(warned);
  EXPECT_LT(maxPoseDifference(dir / "bag_out" / "poses_kitti.txt", dir / "dir_out" / "poses_kitti.txt"), 1e-9);
  fs::remove_all(dir);
}

// Livox CustomMsg (FAST-LIO's input): each point's offset_time (ns) deskews the sweep; mapped
// against the simulator's truth as well as the folder with float64 times.
TEST(RosBag, LivoxCustomMsgIsReadAndDeskews) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag_livox";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --route drive --scans 30 --spacing 7 --sweep 0.1 --quiet",
                dir / "sim.log"),
            0);
  const barymap::test::SequenceFiles files = barymap::test::sequenceFiles(dir / "seq");
  {
    rosbag::Bag bag((dir / "livox.bag").string(), rosbag::bagmode::Write);
    for (size_t k = 0; k < files.scans.size(); ++k) {
      std::vector<double> t;
      const auto points = barymap::io::readPcd(files.scans[k].string(), &t);
      ASSERT_EQ(t.size(), points.size());
      const double t0 = *std::min_element(t.begin(), t.end());
      barymap::test::LivoxCustomMsg m;
      auto put = [&m](const void* p, size_t n) {
        m.bytes.insert(m.bytes.end(), static_cast<const std::uint8_t*>(p), static_cast<const std::uint8_t*>(p) + n);
      };
      const ros::Time st = stamp(files.times[k]);
      const std::uint32_t seq = static_cast<std::uint32_t>(k), frame_len = 5;
      put(&seq, 4), put(&st.sec, 4), put(&st.nsec, 4), put(&frame_len, 4), put("livox", 5);
      const std::uint64_t timebase = static_cast<std::uint64_t>(std::llround(t0 * 1e9));
      const std::uint32_t n = static_cast<std::uint32_t>(points.size());
      const std::uint8_t lidar_id = 0, rsvd[3] = {0, 0, 0};
      put(&timebase, 8), put(&n, 4), put(&lidar_id, 1), put(rsvd, 3), put(&n, 4);
      for (size_t i = 0; i < points.size(); ++i) {
        const std::uint32_t offset = static_cast<std::uint32_t>(std::llround((t[i] - t0) * 1e9));
        const std::uint8_t refl = static_cast<std::uint8_t>(std::min(255.0f, points[i].intensity)), tag = 0, line = 0;
        put(&offset, 4), put(&points[i].x, 12), put(&refl, 1), put(&tag, 1), put(&line, 1);
      }
      bag.write("/livox/lidar", st, m);
    }
  }
  const std::string bag = (dir / "livox.bag").string();
  const auto topics = barymap::rosbag::bagTopics(bag);
  ASSERT_EQ(topics.size(), 1u);
  EXPECT_EQ(topics[0].type, "livox_ros_driver/CustomMsg");
  for (const auto& [in, out, extra] :
       {std::tuple{bag, dir / "livox_out", ""}, std::tuple{bag, dir / "flat_out", " --set preprocess.deskew=false"},
        std::tuple{(dir / "seq" / "scans").string(), dir / "dir_out", ""}})
    ASSERT_EQ(run("map " + in + " -o " + out.string() + " --quiet --allow-degraded" + extra, dir / "map.log"), 0)
        << slurp(dir / "map.log");
  const YAML::Node report = YAML::LoadFile((dir / "livox_out" / "report.json").string());
  EXPECT_EQ(report["deskewed_scans"].as<int>(), 30);
  EXPECT_EQ(barymap::rosbag::BagScanSource(bag).scans().files[3].time, files.times[3]);
  auto ate = [&](const fs::path& out) {
    const auto est = barymap::io::readTrajectory((out / "poses_kitti.txt").string());
    const auto gt = barymap::io::readTrajectory((dir / "seq" / "ground_truth_kitti.txt").string());
    return barymap::backend::absoluteTrajectoryError(est.T_world_pose, gt.T_world_pose).rmse;
  };
  const double folder = ate(dir / "dir_out");
  EXPECT_LT(ate(dir / "livox_out"), folder * 1.15 + 0.01);
  EXPECT_GT(ate(dir / "flat_out"), folder * 1.3);
  fs::remove_all(dir);
}

// NavSatFix: no fix and impossible coordinates are skipped with where and why; an unknown
// covariance takes the defaults, with one warning; a wrong topic names the NavSatFix topics.
TEST(RosBag, NavSatFixStatusCovarianceAndTopicErrors) {
  const fs::path path = barymap::test::scratchDir() / "barymap_rosbag_fixes.bag";
  {
    rosbag::Bag bag(path.string(), rosbag::bagmode::Write);
    for (int k = 0; k < 5; ++k) {
      sensor_msgs::NavSatFix fix;
      fix.header.stamp = ros::Time(100 + k, 0);
      fix.status.status = k == 1 ? sensor_msgs::NavSatStatus::STATUS_NO_FIX : sensor_msgs::NavSatStatus::STATUS_FIX;
      fix.latitude = k == 2 ? 95.0 : 22.3, fix.longitude = 114.2, fix.altitude = 10;
      fix.position_covariance = {4, 0, 0, 0, 9, 0, 0, 0, 16};
      fix.position_covariance_type = k == 4 ? sensor_msgs::NavSatFix::COVARIANCE_TYPE_UNKNOWN
                                            : sensor_msgs::NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN;
      bag.write("/gps", fix.header.stamp, fix);
    }
  }
  const barymap::rosbag::BagFixes fixes = barymap::rosbag::readBagFixes(path.string(), "/gps", 2.5, 5.0);
  ASSERT_EQ(fixes.file.fixes.size(), 3u);
  ASSERT_EQ(fixes.file.skipped.size(), 2u);
  EXPECT_NE(fixes.file.skipped[0].find("/gps[1]: status NO_FIX"), std::string::npos) << fixes.file.skipped[0];
  EXPECT_NE(fixes.file.skipped[1].find("/gps[2]: latitude"), std::string::npos) << fixes.file.skipped[1];
  EXPECT_EQ(fixes.file.fixes[0].time, 100.0);
  EXPECT_NEAR(fixes.file.fixes[0].sigma_h, std::sqrt(6.5), 1e-12);  // the mean of 4 and 9
  EXPECT_NEAR(fixes.file.fixes[0].sigma_v, 4.0, 1e-12);
  EXPECT_EQ(fixes.file.fixes[2].sigma_h, 2.5);
  ASSERT_EQ(fixes.warnings.size(), 1u);
  EXPECT_NE(fixes.warnings[0].find("1 fixes of /gps have no covariance"), std::string::npos) << fixes.warnings[0];
  try {
    barymap::rosbag::readBagFixes(path.string(), "/fix");
    ADD_FAILURE() << "a missing topic was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/gps (5)"), std::string::npos) << e.what();
  }
  fs::remove(path);
}

// A message whose layout does not fit its data is a skipped scan with the reason, not a crash.
TEST(RosBag, MalformedCloudIsSkippedWithTheReason) {
  const fs::path path = barymap::test::scratchDir() / "barymap_rosbag_bad.bag";
  {
    rosbag::Bag bag(path.string(), rosbag::bagmode::Write);
    sensor_msgs::PointCloud2 m;
    m.header.stamp = ros::Time(10, 0);
    m.height = 1, m.width = 1000, m.point_step = 12, m.row_step = 12000;
    m.fields = {field("x", 0, 7), field("y", 4, 7), field("z", 8, 7)};
    m.data.resize(600);  // 50 points' worth
    bag.write("/cloud", m.header.stamp, m);
    m.fields[2] = field("z", 10, 7);  // runs past the point step
    m.data.resize(12000);
    bag.write("/cloud", m.header.stamp, m);
    m.fields = {field("x", 0, 7), field("y", 4, 7)};  // no z
    bag.write("/cloud", m.header.stamp, m);
  }
  const barymap::rosbag::BagScanSource source(path.string());
  ASSERT_EQ(source.scans().files.size(), 3u);
  barymap::frontend::Cloud cloud;
  std::string error;
  EXPECT_FALSE(source.read(0, cloud, error, nullptr));
  EXPECT_NE(error.find("shorter than its layout"), std::string::npos) << error;
  EXPECT_FALSE(source.read(1, cloud, error, nullptr));
  EXPECT_NE(error.find("does not fit the point step"), std::string::npos) << error;
  EXPECT_FALSE(source.read(2, cloud, error, nullptr));
  EXPECT_NE(error.find("no x, y and z"), std::string::npos) << error;
  EXPECT_EQ(source.scans().files[0].time, 10.0);
  fs::remove(path);
}

}  // namespace
