// ROS 2 bags end to end: a simulated sequence written as rosbag2 bags by other implementations
// (rosbags: MCAP with zstd chunks, SQLite split over two files; mcap: lz4 chunks with big-endian
// CDR, no chunks, Livox CustomMsg; a recording cut short) maps to the same poses as the folder it
// was made from. Hostile files, built byte by byte here, are errors with reasons, never crashes.
#include <barymap/rosbag2/bag_source.hpp>

#include <yaml-cpp/yaml.h>

#include "../support/mcap_bytes.hpp"
#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <tuple>

namespace {

namespace fs = std::filesystem;

using barymap::test::maxPoseDifference;
using barymap::test::run;
using barymap::test::slurp;

// Runs tests/rosbag2/write_bags.py; false (and the reason in `why`) when rosbags or mcap is absent.
bool writeBags(const fs::path& seq, const fs::path& out, std::string& why) {
  const fs::path log = out.string() + ".log";
  const std::string cmd = std::string(BARYMAP_TEST_PYTHON) + " " + BARYMAP_WRITE_BAGS + " " + seq.string() + " " +
                          out.string() + " > " + log.string() + " 2>&1";
  const int rc = WEXITSTATUS(std::system(cmd.c_str()));
  why = slurp(log);
  if (rc == 77) return false;
  EXPECT_EQ(rc, 0) << why;
  return rc == 0;
}

YAML::Node report(const fs::path& out) { return YAML::LoadFile((out / "report.json").string()); }

// `barymap eval`'s ATE of a run against the simulator's ground truth.
double ate(const fs::path& out, const fs::path& seq) {
  const fs::path log = out.string() + ".eval";
  EXPECT_EQ(run("eval " + (out / "poses_kitti.txt").string() + " " + (seq / "ground_truth_kitti.txt").string(), log),
            0);
  const std::string text = slurp(log);
  const size_t at = text.find("ATE rmse: ");
  return at == std::string::npos ? 1e9 : std::stod(text.substr(at + 10));
}

TEST(Rosbag2, BagsOfOtherWritersMapToTheFolderPoses) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag2_town";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 9 --quiet", dir / "sim.log"), 0);
  std::string why;
  if (!writeBags(dir / "seq", dir / "bags", why)) GTEST_SKIP() << why;
  const std::string scans = (dir / "seq" / "scans").string(), csv = (dir / "seq" / "gnss.csv").string();
  ASSERT_EQ(run("map " + scans + " -o " + (dir / "dir_gnss").string() + " --quiet --gnss " + csv, dir / "d1.log"), 0)
      << slurp(dir / "d1.log");
  ASSERT_EQ(run("map " + scans + " -o " + (dir / "dir").string() + " --quiet", dir / "d2.log"), 0);

  // rosbag2 folders, with the fixes from their NavSatFix topic.
  for (const char* bag : {"mcap_zstd", "db3_split"}) {
    const fs::path out = dir / (std::string(bag) + "_out");
    ASSERT_EQ(run("map " + (dir / "bags" / bag).string() + " -o " + out.string() + " --quiet --gnss-topic /fix",
                  dir / "bag.log"),
              0)
        << bag << ": " << slurp(dir / "bag.log");
    EXPECT_LT(maxPoseDifference(out / "poses_kitti.txt", dir / "dir_gnss" / "poses_kitti.txt"), 1e-9) << bag;
    EXPECT_EQ(report(out)["scans"].as<int>(), 150) << bag;
    EXPECT_EQ(report(out)["gnss_fixes_matched"].as<int>(), report(dir / "dir_gnss")["gnss_fixes_matched"].as<int>());
  }
  // Single MCAP files: lz4 chunks with big-endian CDR, no chunks, no summary, Livox's own message.
  for (const char* bag : {"lz4_be.mcap", "loose.mcap", "nosummary.mcap", "livox.mcap"}) {
    const fs::path out = dir / (std::string(bag) + "_out");
    ASSERT_EQ(run("map " + (dir / "bags" / bag).string() + " -o " + out.string() + " --quiet", dir / "bag.log"), 0)
        << bag << ": " << slurp(dir / "bag.log");
    EXPECT_LT(maxPoseDifference(out / "poses_kitti.txt", dir / "dir" / "poses_kitti.txt"), 1e-9) << bag;
  }

  // A recording cut short: the scans before the cut are mapped, the rest is reported lost, exit 3.
  const fs::path cut = dir / "cut_out";
  EXPECT_EQ(run("map " + (dir / "bags" / "cut.mcap").string() + " -o " + cut.string(), dir / "cut.log"), 3);
  EXPECT_NE(slurp(dir / "cut.log").find("ends inside the record at byte"), std::string::npos) << slurp(dir / "cut.log");
  const YAML::Node r = report(cut);
  EXPECT_EQ(r["status"].as<std::string>(), "partial");
  EXPECT_GT(r["scans"].as<int>(), 60);
  EXPECT_LT(r["scans"].as<int>(), 150);

  // The library: every topic with its type and count, from the summary and across files.
  const auto topics = barymap::rosbag2::bagTopics((dir / "bags" / "mcap_zstd").string());
  ASSERT_EQ(topics.size(), 3u);
  EXPECT_EQ(topics[0].name, "/camera/info");
  EXPECT_EQ(topics[2].name, "/points");
  EXPECT_EQ(topics[2].type, "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(topics[2].messages, 150u);
  EXPECT_EQ(barymap::rosbag2::bagTopics((dir / "bags" / "db3_split").string())[1].messages, 150u);
  fs::remove_all(dir);
}

// Per-point time in PointCloud2 (t, float64 absolute) and in Livox CustomMsg (offset_time, ns):
// the bags' scans are deskewed as the folder's are.
TEST(Rosbag2, PerPointTimeIsReadAndDeskews) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag2_sweep";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --route drive --scans 30 --spacing 7 --sweep 0.1 --quiet",
                dir / "sim.log"),
            0);
  std::string why;
  if (!writeBags(dir / "seq", dir / "bags", why)) GTEST_SKIP() << why;
  ASSERT_EQ(
      run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "dir").string() + " --quiet --allow-degraded",
          dir / "dir.log"),
      0);
  const std::string bags = (dir / "bags").string();
  const fs::path db3 = dir / "db3_out", livox = dir / "livox_out", flat = dir / "livox_not_deskewed";
  for (const auto& [in, out, extra] :
       {std::tuple{bags + "/db3_split", db3, ""}, std::tuple{bags + "/livox.mcap", livox, ""},
        std::tuple{bags + "/livox.mcap", flat, " --set preprocess.deskew=false"}}) {
    ASSERT_EQ(
        run("map " + in + " --topic /points -o " + out.string() + " --quiet --allow-degraded" + extra, dir / "bag.log"),
        0)
        << slurp(dir / "bag.log");
  }
  EXPECT_EQ(report(db3)["deskewed_scans"].as<int>(), 30);
  EXPECT_LT(maxPoseDifference(db3 / "poses_kitti.txt", dir / "dir" / "poses_kitti.txt"), 1e-9);
  // Livox stamps points in whole nanoseconds from its time base, not the folder's float64 seconds:
  // GICP then takes other (as good) paths, so the run is held to the truth, and deskewing must pay.
  EXPECT_EQ(report(livox)["deskewed_scans"].as<int>(), 30);
  const double folder_ate = ate(dir / "dir", dir / "seq");
  EXPECT_LT(ate(livox, dir / "seq"), folder_ate * 1.15 + 0.01);
  EXPECT_GT(ate(flat, dir / "seq"), folder_ate * 1.3);
  fs::remove_all(dir);
}

// ---- MCAP built by hand (tests/support/mcap_bytes.hpp): the hostile inputs ----

using barymap::test::Bytes;
using barymap::test::cdrCloud;
using barymap::test::cdrFix;

std::string mcap(const std::string& type, const std::vector<std::string>& payloads) {
  return barymap::test::mcapFile(type, payloads);
}
std::string cloud(std::uint32_t n, std::uint32_t data_bytes, std::uint32_t row_step, const std::string& frame = "l") {
  return cdrCloud(n, data_bytes, row_step, frame);
}

fs::path writeFile(const std::string& name, const std::string& bytes) {
  const fs::path p = barymap::test::scratchDir() / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

TEST(Rosbag2, HostileMessagesAreSkippedWithTheirReason) {
  std::string past_end = cloud(4, 48, 48, "lidar");
  past_end.resize(14);  // the frame id's length says more than the message holds
  const fs::path p = writeFile("barymap_rosbag2_hostile.mcap",
                               mcap("sensor_msgs/msg/PointCloud2", {cloud(4, 48, 48), cloud(1000, 48, 12000), past_end,
                                                                    std::string("\x07\x07\0\0", 4)}));
  const barymap::rosbag2::BagScanSource source(p.string());
  ASSERT_EQ(source.scans().files.size(), 4u);
  EXPECT_DOUBLE_EQ(source.scans().files[0].time, 5.0);  // the header stamp, not the log time
  barymap::frontend::Cloud c;
  std::string error;
  EXPECT_TRUE(source.read(0, c, error, nullptr)) << error;
  EXPECT_EQ(c.size(), 4u);
  EXPECT_FLOAT_EQ(c[3].x, 2.0f);  // the 10th float of 0..6 repeating
  EXPECT_FALSE(source.read(1, c, error, nullptr));
  EXPECT_NE(error.find("is more than the cloud's 48 bytes"), std::string::npos) << error;
  EXPECT_FALSE(source.read(2, c, error, nullptr));
  EXPECT_NE(error.find("the message ends at byte 14"), std::string::npos) << error;
  EXPECT_FALSE(source.read(3, c, error, nullptr));
  EXPECT_NE(error.find("encapsulation"), std::string::npos) << error;
  fs::remove(p);
}

TEST(Rosbag2, ARecordLongerThanTheFileEndsTheReadingWithAWarning) {
  std::string bytes = mcap("sensor_msgs/msg/PointCloud2", {cloud(4, 48, 48), cloud(4, 48, 48)});
  // The second message's length field claims 2^40 bytes.
  const size_t second =
      bytes.rfind(std::string("\x05", 1) + std::string(1, static_cast<char>(cloud(4, 48, 48).size() + 22)));
  ASSERT_NE(second, std::string::npos);
  const std::uint64_t huge = std::uint64_t{1} << 40;
  std::memcpy(&bytes[second + 1], &huge, 8);
  const fs::path p = writeFile("barymap_rosbag2_long.mcap", bytes);
  const barymap::rosbag2::BagScanSource source(p.string());
  EXPECT_EQ(source.scans().files.size(), 1u);
  ASSERT_EQ(source.scans().skipped_entries.size(), 1u);
  EXPECT_NE(source.scans().skipped_entries[0].second.find("ends inside the record at byte " + std::to_string(second)),
            std::string::npos)
      << source.scans().skipped_entries[0].second;
  // A chunk whose zstd frame is garbage: skipped, with the reason, and the file goes on.
  Bytes chunk;
  chunk.put(std::uint64_t{0}).put(std::uint64_t{0}).put(std::uint64_t{100}).put(std::uint32_t{0}).str("zstd");
  chunk.put(std::uint64_t{6});
  chunk.s += "garbag";
  std::string with_chunk = mcap("sensor_msgs/msg/PointCloud2", {cloud(4, 48, 48)});
  with_chunk.insert(with_chunk.find(std::string("\x05", 1), 8), Bytes().record(0x06, chunk).s);
  const fs::path q = writeFile("barymap_rosbag2_chunk.mcap", with_chunk);
  const barymap::rosbag2::BagScanSource chunked(q.string());
  EXPECT_EQ(chunked.scans().files.size(), 1u);
  ASSERT_EQ(chunked.scans().skipped_entries.size(), 1u);
  EXPECT_NE(chunked.scans().skipped_entries[0].second.find("zstd"), std::string::npos)
      << chunked.scans().skipped_entries[0].second;
  fs::remove(p);
  fs::remove(q);
}

// Loose messages or one chunk (none, zstd, lz4), with a summary (channels, chunk index,
// statistics) or without: the same scans, fixes and topic counts.
TEST(Rosbag2, EveryMcapLayoutReadsTheSameScansAndFixes) {
  std::vector<barymap::test::McapMessage> messages;
  for (int k = 0; k < 3; ++k) messages.push_back({1, cloud(4 + k, 12 * (4 + k), 12 * (4 + k))});
  messages.push_back({2, cdrFix(7, 22.3, 114.2, 10, 1.5)});
  messages.push_back({2, cdrFix(8, 22.4, 114.3, 11, 1.5)});
  for (const barymap::test::McapLayout& layout : std::vector<barymap::test::McapLayout>{{false, "", false},
                                                                                        {false, "", true},
                                                                                        {true, "", false},
                                                                                        {true, "zstd", true},
                                                                                        {true, "lz4", true},
                                                                                        {true, "lz4", false}}) {
    const std::string what = std::string(layout.chunked ? "chunked " : "loose ") + layout.compression +
                             (layout.summary ? " with summary" : "");
    const fs::path p = writeFile(
        "barymap_rosbag2_layout.mcap",
        barymap::test::mcapFile({"/points", "/fix"}, {"sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/NavSatFix"},
                                messages, layout));
    const auto topics = barymap::rosbag2::bagTopics(p.string());
    ASSERT_EQ(topics.size(), 2u) << what;
    EXPECT_EQ(topics[0].name, "/fix");
    EXPECT_EQ(topics[0].messages, 2u) << what;
    EXPECT_EQ(topics[1].messages, 3u) << what;
    const barymap::rosbag2::BagScanSource source(p.string());
    ASSERT_EQ(source.scans().files.size(), 3u) << what;
    EXPECT_TRUE(source.scans().skipped_entries.empty()) << what;
    barymap::frontend::Cloud c;
    std::string error;
    for (size_t k = 0; k < 3; ++k) {
      ASSERT_TRUE(source.read(k, c, error, nullptr)) << what << ": " << error;
      EXPECT_EQ(c.size(), 4 + k) << what;
      EXPECT_FLOAT_EQ(c[1].y, 4.0f) << what;  // the 5th float of 0..6 repeating
    }
    const auto fixes = barymap::rosbag2::readBagFixes(p.string(), "");
    ASSERT_EQ(fixes.file.fixes.size(), 2u) << what;
    EXPECT_DOUBLE_EQ(fixes.file.fixes[1].lat, 22.4);
    EXPECT_DOUBLE_EQ(fixes.file.fixes[1].time, 8.0);
    EXPECT_NEAR(fixes.file.fixes[0].sigma_h, 1.5, 1e-12);
    fs::remove(p);
  }
}

TEST(Rosbag2, RawPacketTopicsAreNamedWithHowToGetClouds) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_rosbag2_packets";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path p = dir / "drive.mcap";
  std::ofstream(p, std::ios::binary) << mcap("velodyne_msgs/msg/VelodyneScan", {std::string("\0\x01\0\0", 4)});
  EXPECT_EQ(run("map " + p.string() + " -o " + (dir / "out").string(), dir / "map.log"), 2);
  const std::string log = slurp(dir / "map.log");
  EXPECT_NE(log.find("/points [velodyne_msgs/msg/VelodyneScan]"), std::string::npos) << log;
  EXPECT_NE(log.find("raw sensor packets"), std::string::npos) << log;
  EXPECT_NE(log.find("velodyne_pointcloud"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir / "out" / "report.json"));
  // Not a bag at all: the file is named.
  std::ofstream(dir / "notes.mcap") << "hello";
  EXPECT_EQ(run("map " + (dir / "notes.mcap").string() + " -o " + (dir / "out").string(), dir / "bad.log"), 1);
  EXPECT_NE(slurp(dir / "bad.log").find("is not an MCAP file"), std::string::npos) << slurp(dir / "bad.log");
  fs::remove_all(dir);
}

}  // namespace
