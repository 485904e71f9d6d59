// libFuzzer: the CDR decoders of the ROS 2 messages barymap reads, on one message's bytes.
#include "cdr.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace d = barymap::rosbag2::detail;
  std::vector<barymap::io::PointXYZI> points;
  std::vector<double> time;
  try {
    d::decodePointCloud2(data, size, points, &time);
    if (!time.empty() && time.size() != points.size()) __builtin_trap();
  } catch (const std::exception&) {
  }
  try {
    d::decodeLivoxCustom(data, size, points, &time);
  } catch (const std::exception&) {
  }
  try {
    d::decodeNavSatFix(data, size);
  } catch (const std::exception&) {
  }
  return 0;
}
