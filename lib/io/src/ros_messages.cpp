// PointCloud2 point layouts: every offset and size checked against the message before reading.
#include <barymap/io/ros_messages.hpp>
#include <barymap/io/scan_readers.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace barymap::io {

namespace {

double fieldValue(const std::uint8_t* p, std::uint8_t type, bool big) {
  std::uint8_t b[8];
  const int n = pointFieldSize(type);
  std::memcpy(b, p, static_cast<size_t>(n));
  if (big) std::reverse(b, b + n);
  auto as = [&b](auto v) {
    std::memcpy(&v, b, sizeof v);
    return static_cast<double>(v);
  };
  switch (type) {
    case 1: return as(std::int8_t{});
    case 2: return as(std::uint8_t{});
    case 3: return as(std::int16_t{});
    case 4: return as(std::uint16_t{});
    case 5: return as(std::int32_t{});
    case 6: return as(std::uint32_t{});
    case 7: return as(float{});
    default: return as(double{});
  }
}

const PointField* find(const CloudLayout& layout, const char* name) {
  for (const PointField& f : layout.fields)
    if (f.name == name) return &f;
  return nullptr;
}

bool isOneOf(const std::string& type, const std::vector<std::string>& types) {
  return std::find(types.begin(), types.end(), type) != types.end();
}

// "a (n), b (m)" of the topics of these types, or "none".
std::string topicsOf(const std::vector<BagTopic>& topics, const std::vector<std::string>& types) {
  std::string list;
  for (const BagTopic& t : topics)
    if (isOneOf(t.type, types)) list += (list.empty() ? "" : ", ") + t.name + " (" + std::to_string(t.messages) + ")";
  return list.empty() ? "none" : list;
}

// How to turn a driver's raw packets into clouds, for a topic of that type, or "".
std::string packetHint(const std::vector<BagTopic>& topics) {
  for (const BagTopic& t : topics) {
    const std::string& ty = t.type;
    if (ty.find("velodyne_msgs") == 0 || ty.find("ouster") == 0 || ty.find("hesai") == 0 ||
        ty.find("PacketMsg") != std::string::npos || ty.find("/Packet") != std::string::npos)
      return "; " + t.name + " holds raw sensor packets (" + ty +
             "), which barymap does not decode: replay the bag through the driver's own cloud node "
             "(velodyne_pointcloud, ouster_ros, ...) and record its sensor_msgs PointCloud2 output";
  }
  return "";
}

}  // namespace

std::string chooseTopic(const std::vector<BagTopic>& topics, const std::string& path, const std::string& wanted,
                        const std::vector<std::string>& types, const char* option) {
  std::vector<std::string> matching;
  for (const BagTopic& t : topics)
    if (isOneOf(t.type, types)) matching.push_back(t.name);
  std::string kinds;
  for (const std::string& t : types) kinds += (kinds.empty() ? "" : " or ") + t;
  std::string all;
  for (const BagTopic& t : topics) all += (all.empty() ? "" : ", ") + t.name + " [" + t.type + "]";
  all = " (all topics: " + (all.empty() ? std::string("none") : all) + ")";
  if (!wanted.empty()) {
    if (std::find(matching.begin(), matching.end(), wanted) != matching.end()) return wanted;
    throw std::invalid_argument(std::string(option) + " " + wanted + ": '" + path + "' has no " + kinds +
                                " topic of that name; its " + kinds + " topics: " + topicsOf(topics, types) + all +
                                packetHint(topics));
  }
  if (matching.size() == 1) return matching[0];
  if (matching.empty())
    throw std::invalid_argument("'" + path + "' has no " + kinds + " topic" + all + packetHint(topics));
  std::vector<std::string> present;  // the types of the candidates alone, to keep the message short
  for (const BagTopic& t : topics)
    if (isOneOf(t.type, types) && !isOneOf(t.type, present)) present.push_back(t.type);
  std::string present_kinds;
  for (const std::string& t : present) present_kinds += (present_kinds.empty() ? "" : " or ") + t;
  throw std::invalid_argument("'" + path + "' has several " + present_kinds + " topics (" + topicsOf(topics, types) +
                              "): choose one with " + option);
}

int pointFieldSize(std::uint8_t datatype) {
  static const int sizes[9] = {0, 1, 1, 2, 2, 4, 4, 4, 8};
  return datatype >= 1 && datatype <= 8 ? sizes[datatype] : 0;
}

void decodeCloud(const CloudLayout& layout, const std::uint8_t* data, std::size_t size, std::vector<PointXYZI>& points,
                 std::vector<double>* raw_time) {
  for (const PointField& f : layout.fields) {
    if (pointFieldSize(f.datatype) == 0)
      throw std::runtime_error("field '" + f.name + "' has unknown datatype " + std::to_string(f.datatype));
    if (static_cast<std::uint64_t>(f.offset) + pointFieldSize(f.datatype) > layout.point_step)
      throw std::runtime_error("field '" + f.name + "' at offset " + std::to_string(f.offset) +
                               " does not fit the point step " + std::to_string(layout.point_step));
  }
  const PointField *fx = find(layout, "x"), *fy = find(layout, "y"), *fz = find(layout, "z");
  const PointField* fi = find(layout, "intensity");
  if (!fx || !fy || !fz) throw std::runtime_error("the cloud has no x, y and z fields");
  const PointField* ft = nullptr;
  for (const char* name : kTimeFields)
    if (!ft) ft = find(layout, name);
  // Drivers that stamp each point absolutely in two integers (seconds, nanoseconds).
  const PointField *fsec = ft ? nullptr : find(layout, "time_sec"), *fnsec = ft ? nullptr : find(layout, "time_nsec");
  const std::uint64_t width = layout.width, height = layout.height, step = layout.point_step, row = layout.row_step;
  if (width * step > row && height > 0)
    throw std::runtime_error("row_step " + std::to_string(row) + " is shorter than width x point_step");
  if (height > 0 && width > 0 && (height - 1) * row + width * step > size)
    throw std::runtime_error("the data (" + std::to_string(size) + " bytes) is shorter than its layout (" +
                             std::to_string(height) + " x " + std::to_string(width) + " points of " +
                             std::to_string(step) + " bytes, rows of " + std::to_string(row) + ")");
  points.clear();
  if (width > 0) points.reserve(width * height);
  if (raw_time) raw_time->clear();
  const bool big = layout.is_bigendian;
  const bool timed = raw_time && (ft || (fsec && fnsec));
  for (std::uint64_t r = 0; r < height; ++r)
    for (std::uint64_t c = 0; c < width; ++c) {
      const std::uint8_t* p = data + r * row + c * step;
      PointXYZI q;
      q.x = static_cast<float>(fieldValue(p + fx->offset, fx->datatype, big));
      q.y = static_cast<float>(fieldValue(p + fy->offset, fy->datatype, big));
      q.z = static_cast<float>(fieldValue(p + fz->offset, fz->datatype, big));
      q.intensity = fi ? static_cast<float>(fieldValue(p + fi->offset, fi->datatype, big)) : 0.0f;
      points.push_back(q);
      if (!timed) continue;
      if (ft)
        raw_time->push_back(fieldValue(p + ft->offset, ft->datatype, big));
      else
        raw_time->push_back(fieldValue(p + fsec->offset, fsec->datatype, big) +
                            1e-9 * fieldValue(p + fnsec->offset, fnsec->datatype, big));
    }
}

std::string toGeodeticFix(const NavSatFix& m, double default_sigma_h, double default_sigma_v, GeodeticFix& fix,
                          bool* assumed) {
  fix.time = m.time;
  fix.lat = m.latitude, fix.lon = m.longitude, fix.alt = m.altitude;
  if (assumed) *assumed = false;
  if (m.status < 0) return "status NO_FIX";
  const std::string problem = geodeticProblem(fix.lat, fix.lon, fix.alt);
  if (!problem.empty()) return problem;
  const double* c = m.position_covariance;
  if (m.position_covariance_type == 0) {
    fix.sigma_h = default_sigma_h, fix.sigma_v = default_sigma_v;
    if (assumed) *assumed = true;
  } else {
    fix.sigma_h = std::sqrt(0.5 * (c[0] + c[4]));
    fix.sigma_v = std::sqrt(c[8]);
  }
  if (!(fix.sigma_h > 0) || !(fix.sigma_v > 0) || !std::isfinite(fix.sigma_h) || !std::isfinite(fix.sigma_v))
    return "the position covariance is not positive";
  return "";
}

std::string assumedSigmaWarning(int count, const std::string& topic, double sigma_h, double sigma_v) {
  if (count == 0) return "";
  return std::to_string(count) + " fixes of " + topic + " have no covariance: sigma " + std::to_string(sigma_h) +
         " m horizontal, " + std::to_string(sigma_v) + " m vertical assumed";
}

}  // namespace barymap::io
