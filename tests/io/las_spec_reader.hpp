// Tests: a LAS 1.4 reader written from the specification (ASPRS LAS 1.4 R15, tables 3, 4 and 19),
// independent of lib/io's writer: used to check what barymap writes.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace barymap::test {

struct LasFile {
  int version_major = 0, version_minor = 0, point_format = -1, record_length = 0;
  std::uint16_t global_encoding = 0;
  std::uint64_t point_count = 0;
  std::uint64_t points_by_return[15] = {};
  Eigen::Vector3d scale, offset, min, max;
  std::string wkt;  // from the LASF_Projection VLR, record 2112
  struct Point {
    Eigen::Vector3d xyz;
    std::uint16_t intensity;
    int return_number, number_of_returns;
  };
  std::vector<Point> points;
};

template <class T>
T at(const std::string& b, size_t offset) {
  if (offset + sizeof(T) > b.size()) throw std::runtime_error("LAS: read past the end");
  T v;
  std::memcpy(&v, b.data() + offset, sizeof(T));
  return v;
}

inline LasFile readLasBySpec(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string b = ss.str();
  if (b.compare(0, 4, "LASF") != 0) throw std::runtime_error("LAS: no LASF signature");
  LasFile f;
  f.global_encoding = at<std::uint16_t>(b, 6);
  f.version_major = at<std::uint8_t>(b, 24);
  f.version_minor = at<std::uint8_t>(b, 25);
  const auto header_size = at<std::uint16_t>(b, 94);
  const auto point_offset = at<std::uint32_t>(b, 96);
  const auto vlr_count = at<std::uint32_t>(b, 100);
  f.point_format = at<std::uint8_t>(b, 104);
  f.record_length = at<std::uint16_t>(b, 105);
  for (int a = 0; a < 3; ++a) {
    f.scale[a] = at<double>(b, 131 + 8 * a);
    f.offset[a] = at<double>(b, 155 + 8 * a);
    f.max[a] = at<double>(b, 179 + 16 * a);
    f.min[a] = at<double>(b, 187 + 16 * a);
  }
  f.point_count = at<std::uint64_t>(b, 247);
  for (int r = 0; r < 15; ++r) f.points_by_return[r] = at<std::uint64_t>(b, 255 + 8 * r);
  if (header_size != 375) throw std::runtime_error("LAS 1.4 header size is 375, got " + std::to_string(header_size));
  size_t pos = header_size;
  for (std::uint32_t v = 0; v < vlr_count; ++v) {
    const std::string user(b.data() + pos + 2, strnlen(b.data() + pos + 2, 16));
    const auto record = at<std::uint16_t>(b, pos + 18);
    const auto length = at<std::uint16_t>(b, pos + 20);
    if (user == "LASF_Projection" && record == 2112)
      f.wkt = std::string(b.data() + pos + 54, strnlen(b.data() + pos + 54, length));
    pos += 54 + length;
  }
  if (pos != point_offset)
    throw std::runtime_error("LAS: VLRs end at " + std::to_string(pos) + ", points start at " +
                             std::to_string(point_offset));
  if (f.point_format != 6) throw std::runtime_error("this reader knows PDRF 6 only");
  for (std::uint64_t k = 0; k < f.point_count; ++k) {
    const size_t r = point_offset + k * f.record_length;
    LasFile::Point p;
    for (int a = 0; a < 3; ++a) p.xyz[a] = at<std::int32_t>(b, r + 4 * a) * f.scale[a] + f.offset[a];
    p.intensity = at<std::uint16_t>(b, r + 12);
    const auto returns = at<std::uint8_t>(b, r + 14);
    p.return_number = returns & 0x0F;
    p.number_of_returns = returns >> 4;
    f.points.push_back(p);
  }
  if (point_offset + f.point_count * f.record_length != b.size())
    throw std::runtime_error("LAS: file size does not match the point count");
  return f;
}

}  // namespace barymap::test
