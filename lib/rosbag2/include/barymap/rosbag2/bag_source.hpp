// ROS 2 bags (component barymap::rosbag2, no ROS installation needed): a rosbag2 folder
// (metadata.yaml and its .mcap or .db3 files) or one .mcap or .db3 file. sensor_msgs/msg/
// PointCloud2 and Livox's CustomMsg as the scans to map, sensor_msgs/msg/NavSatFix as GNSS fixes.
// MCAP is read chunked or not, zstd or lz4, with its summary or, when a recording was cut short
// and has none, linearly up to where it stops; SQLite through libsqlite3. Messages are read one at
// a time: memory does not grow with the bag.
#pragma once

#include <barymap/frontend/scan_source.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/ros_messages.hpp>

#include <memory>
#include <string>
#include <vector>

namespace barymap::rosbag2 {

// Whether `path` looks like a ROS 2 bag: an .mcap or .db3 file, or a folder holding
// metadata.yaml or such files.
bool isBag(const std::string& path);

// Every topic of the bag with its type and message count, over all its files; throws
// std::runtime_error naming the file that is not a readable bag.
std::vector<io::BagTopic> bagTopics(const std::string& path);

// The scan messages of one topic (PointCloud2 or Livox CustomMsg) in the order they were
// recorded, across the bag's files; a scan's time is its header stamp. An empty `topic` takes the
// bag's only such topic; std::invalid_argument naming every topic and its type otherwise.
class BagScanSource : public frontend::ScanSource {
 public:
  BagScanSource(const std::string& path, const std::string& topic = "");
  ~BagScanSource() override;
  const frontend::ScanList& scans() const override;
  // As the ROS 1 reader: x y z of any number type, intensity, per-point time for deskewing; a
  // message that does not decode is an error for that scan, not for the run.
  bool read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const override;
  std::string description() const override;
  const std::string& topic() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The NavSatFix messages of `topic` as GNSS fixes, as rosbag::readBagFixes does for ROS 1.
using io::BagFixes;
BagFixes readBagFixes(const std::string& path, const std::string& topic, double default_sigma_h = 2.5,
                      double default_sigma_v = 5.0);

}  // namespace barymap::rosbag2
