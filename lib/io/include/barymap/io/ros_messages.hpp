// I/O: the sensor_msgs messages barymap reads (PointCloud2, NavSatFix), decoded without ROS:
// shared by the ROS 1 and ROS 2 bag readers, whose containers differ but whose messages agree.
#pragma once

#include <barymap/io/gnss_io.hpp>
#include <barymap/io/point_cloud_io.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace barymap::io {

struct PointField {
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = 0;  // sensor_msgs/PointField: 1 INT8 ... 7 FLOAT32, 8 FLOAT64
  std::uint32_t count = 1;
};

struct CloudLayout {
  std::uint32_t height = 0, width = 0, point_step = 0, row_step = 0;
  bool is_bigendian = false;
  std::vector<PointField> fields;
};

// Bytes of one PointField datatype (0 for a datatype that does not exist).
int pointFieldSize(std::uint8_t datatype);

// The points of `data` (x y z of any number type, intensity when present) and, with `raw_time`,
// the per-point stamps of the first field of kTimeFields as stored, or the absolute pair
// `time_sec` + `time_nsec` as seconds. Throws std::runtime_error naming what does not fit: a field
// past the point step, a row shorter than its points, data shorter than height x row_step.
void decodeCloud(const CloudLayout& layout, const std::uint8_t* data, std::size_t size, std::vector<PointXYZI>& points,
                 std::vector<double>* raw_time);

// The points of a Livox CustomMsg (livox_ros_driver and livox_ros_driver2 alike), read with `r`
// from just after their count `n`: offset_time (ns from the time base, into `raw_time` when given),
// x y z float32, reflectivity (the intensity), tag and line (skipped). `r` is the container's
// reader: r.u32(), r.f32(), r.u8(), each throwing at the end of the message.
template <class Reader>
void readLivoxPoints(Reader& r, std::uint32_t n, std::vector<PointXYZI>& points, std::vector<double>* raw_time) {
  points.clear();
  points.reserve(n);
  if (raw_time) raw_time->clear();
  for (std::uint32_t k = 0; k < n; ++k) {
    const std::uint32_t offset_time = r.u32();
    PointXYZI p;
    p.x = r.f32(), p.y = r.f32(), p.z = r.f32();
    p.intensity = r.u8();
    r.u8(), r.u8();  // tag, line
    points.push_back(p);
    if (raw_time) raw_time->push_back(offset_time);
  }
}

struct NavSatFix {
  double time = 0.0;  // header stamp, seconds
  int status = -1;    // NavSatStatus: -1 NO_FIX, 0 FIX, 1 SBAS, 2 GBAS
  double latitude = 0.0, longitude = 0.0, altitude = 0.0;
  double position_covariance[9] = {};
  int position_covariance_type = 0;  // 0 UNKNOWN, 1 APPROXIMATED, 2 DIAGONAL_KNOWN, 3 KNOWN
};

// A topic of a bag (ROS 1 or 2): its name, message type ("sensor_msgs/PointCloud2" in ROS 1,
// "sensor_msgs/msg/PointCloud2" in ROS 2) and message count.
struct BagTopic {
  std::string name;
  std::string type;
  size_t messages = 0;
};

// The topic to read of those whose type is one of `types`: `wanted`, or the only one when
// `wanted` is empty. Throws std::invalid_argument otherwise, naming the topics of those types,
// every topic with its type, and for raw sensor packets (Velodyne, Ouster, Hesai) how to get
// clouds. `option` is the command-line option that chooses ("--topic").
std::string chooseTopic(const std::vector<BagTopic>& topics, const std::string& path, const std::string& wanted,
                        const std::vector<std::string>& types, const char* option);

// A NavSatFix as a fix to fuse, sigmas from its covariance (horizontal: the root of the mean of
// the east and north variances) or, when it has none, `default_sigma_h/v` (and `*assumed` set).
// An empty string, or why the fix is not used (NO_FIX, impossible coordinates, a covariance
// that is not positive).
std::string toGeodeticFix(const NavSatFix& m, double default_sigma_h, double default_sigma_v, GeodeticFix& fix,
                          bool* assumed);

// A bag's NavSatFix topic as fixes: the usable ones, the rest in file.skipped with where and why.
struct BagFixes {
  GnssFile file;
  std::vector<std::string> warnings;
};

// The one warning for the fixes of `topic` that had no covariance (`count` of them, none: "").
std::string assumedSigmaWarning(int count, const std::string& topic, double sigma_h, double sigma_v);

}  // namespace barymap::io
