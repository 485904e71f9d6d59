// ROS 1 bags (optional component barymap::rosbag, built when Debian's librosbag-storage-dev and
// libsensor-msgs-dev are found; no ROS installation needed): sensor_msgs/PointCloud2 or Livox
// CustomMsg messages as the scans to map, sensor_msgs/NavSatFix as GNSS fixes. ROS headers stay out of this header.
#pragma once

#include <barymap/frontend/scan_source.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/ros_messages.hpp>

#include <memory>
#include <string>
#include <vector>

namespace barymap::rosbag {

using io::BagTopic;

// Every topic of the bag with its type and message count; throws std::runtime_error naming the
// file when it is not a readable ROS 1 bag.
std::vector<BagTopic> bagTopics(const std::string& path);

// The PointCloud2 (or Livox CustomMsg, livox_ros_driver and livox_ros_driver2, each point with
// its offset time) messages of one topic, in bag order; a scan's time is its header stamp. An
// empty `topic` takes the bag's only such topic. Throws std::invalid_argument naming the cloud
// topics that exist when `topic` is not one of them, or when it is empty and there are none or
// several.
class BagScanSource : public frontend::ScanSource {
 public:
  BagScanSource(const std::string& path, const std::string& topic = "");
  ~BagScanSource() override;
  const frontend::ScanList& scans() const override;
  // x y z (float32 or float64), intensity when present, and per-point time (a field of
  // io::kTimeFields, any number type) for deskewing. A message whose layout does not fit its data
  // is an error for that scan, not a crash.
  bool read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const override;
  std::string description() const override;
  const std::string& topic() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The NavSatFix messages of `topic` as GNSS fixes (time = header stamp): a fix with status
// NO_FIX, impossible coordinates or non-finite values is skipped and listed. Sigmas come from the
// position covariance (horizontal: the root of the mean of the east and north variances); where
// it is unknown, `default_sigma_h/v` are used, with one warning. Throws std::invalid_argument
// naming the NavSatFix topics when `topic` is not one of them.
using io::BagFixes;
BagFixes readBagFixes(const std::string& path, const std::string& topic, double default_sigma_h = 2.5,
                      double default_sigma_v = 5.0);

}  // namespace barymap::rosbag
