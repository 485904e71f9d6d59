// ROS 2 messages in CDR (the DDS wire encoding rosbag2 stores): the few barymap reads, decoded
// from bytes with every length checked against the message (a hostile length is an error, never
// a read past the end).
#pragma once

#include <barymap/io/ros_messages.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace barymap::rosbag2::detail {

// A bounded reader of one CDR message: the 4-byte encapsulation header chooses the byte order
// and the alignment rule (classic CDR aligns to 8, XCDR2 to 4).
class CdrReader {
 public:
  CdrReader(const std::uint8_t* data, std::size_t size);
  std::uint8_t u8();
  std::uint16_t u16();
  std::uint32_t u32();
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::uint64_t u64();
  float f32();
  double f64();
  std::string string();
  // A sequence<uint8>: its length, and `*data` left on its first byte (not copied).
  std::size_t bytes(const std::uint8_t** data);
  double stamp();  // builtin_interfaces/Time as seconds
  std::size_t offset() const { return pos_; }

 private:
  void align(std::size_t n);
  const std::uint8_t* need(std::size_t n);
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 4, max_align_ = 8;
  bool swap_ = false;
};

// The header stamp of any message that starts with a std_msgs/Header.
double headerStamp(const std::uint8_t* data, std::size_t size);

// sensor_msgs/msg/PointCloud2 as points (and raw per-point stamps); std::runtime_error naming
// what does not fit.
void decodePointCloud2(const std::uint8_t* data, std::size_t size, std::vector<io::PointXYZI>& points,
                       std::vector<double>* raw_time);

// livox_ros_driver(2)/msg/CustomMsg: Livox's own point list, each point with its offset time
// in nanoseconds from the message's time base.
void decodeLivoxCustom(const std::uint8_t* data, std::size_t size, std::vector<io::PointXYZI>& points,
                       std::vector<double>* raw_time);

// sensor_msgs/msg/NavSatFix.
io::NavSatFix decodeNavSatFix(const std::uint8_t* data, std::size_t size);

}  // namespace barymap::rosbag2::detail
