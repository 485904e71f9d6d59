// ROS 1 bags: PointCloud2 scans and NavSatFix fixes, through rosbag_storage.
#include <barymap/io/scan_readers.hpp>
#include <barymap/rosbag/bag_source.hpp>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace barymap::rosbag {

namespace {

constexpr const char* kCloudType = "sensor_msgs/PointCloud2";
constexpr const char* kFixType = "sensor_msgs/NavSatFix";

void openBag(::rosbag::Bag& bag, const std::string& path) {
  try {
    bag.open(path, ::rosbag::bagmode::Read);
  } catch (const ::rosbag::BagException& e) {
    throw std::runtime_error("'" + path + "' is not a readable ROS 1 bag: " + e.what());
  }
}

// "a, b" of the topics of one type, or "none".
std::string topicsOf(const std::vector<BagTopic>& topics, const std::string& type) {
  std::string list;
  for (const BagTopic& t : topics)
    if (t.type == type) list += (list.empty() ? "" : ", ") + t.name + " (" + std::to_string(t.messages) + ")";
  return list.empty() ? "none" : list;
}

std::string chooseTopic(const std::string& path, const std::string& wanted, const std::string& type,
                        const char* option) {
  const std::vector<BagTopic> topics = bagTopics(path);
  std::vector<std::string> matching;
  for (const BagTopic& t : topics)
    if (t.type == type) matching.push_back(t.name);
  if (!wanted.empty()) {
    if (std::find(matching.begin(), matching.end(), wanted) != matching.end()) return wanted;
    std::string all;
    for (const BagTopic& t : topics) all += (all.empty() ? "" : ", ") + t.name + " [" + t.type + "]";
    throw std::invalid_argument(std::string(option) + " " + wanted + ": '" + path + "' has no " + type +
                                " topic of that name; its " + type + " topics: " + topicsOf(topics, type) +
                                " (all topics: " + (all.empty() ? "none" : all) + ")");
  }
  if (matching.size() == 1) return matching[0];
  throw std::invalid_argument("'" + path + "' has " + (matching.empty() ? "no" : "several") + " " + type + " topics (" +
                              topicsOf(topics, type) + "): choose one with " + option);
}

double stampSeconds(const ros::Time& t) { return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nsec); }

// One PointCloud2 field as a double, from its datatype (sensor_msgs/PointField constants).
double fieldValue(const std::uint8_t* p, std::uint8_t type, bool big) {
  std::uint8_t b[8];
  static const int sizes[9] = {0, 1, 1, 2, 2, 4, 4, 4, 8};
  const int n = sizes[type];
  std::memcpy(b, p, static_cast<size_t>(n));
  if (big) std::reverse(b, b + n);
  switch (type) {
    case 1: {
      std::int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case 2: return b[0];
    case 3: {
      std::int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case 4: {
      std::uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case 5: {
      std::int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case 6: {
      std::uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case 7: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    default: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
}

int fieldSize(std::uint8_t type) {
  static const int sizes[9] = {0, 1, 1, 2, 2, 4, 4, 4, 8};
  return type >= 1 && type <= 8 ? sizes[type] : 0;
}

// Points and raw per-point stamps of a cloud message; an error naming what does not fit.
void decode(const sensor_msgs::PointCloud2& m, std::vector<io::PointXYZI>& points, std::vector<double>* raw_time) {
  const sensor_msgs::PointField* fx = nullptr;
  const sensor_msgs::PointField* fy = nullptr;
  const sensor_msgs::PointField* fz = nullptr;
  const sensor_msgs::PointField* fi = nullptr;
  const sensor_msgs::PointField* ft = nullptr;
  for (const sensor_msgs::PointField& f : m.fields) {
    if (fieldSize(f.datatype) == 0)
      throw std::runtime_error("field '" + f.name + "' has unknown datatype " + std::to_string(f.datatype));
    if (static_cast<std::uint64_t>(f.offset) + fieldSize(f.datatype) > m.point_step)
      throw std::runtime_error("field '" + f.name + "' at offset " + std::to_string(f.offset) +
                               " does not fit the point step " + std::to_string(m.point_step));
    if (f.name == "x") fx = &f;
    if (f.name == "y") fy = &f;
    if (f.name == "z") fz = &f;
    if (f.name == "intensity") fi = &f;
  }
  if (raw_time)
    for (const char* name : io::kTimeFields) {
      if (ft) break;
      for (const sensor_msgs::PointField& f : m.fields)
        if (f.name == name) ft = &f;
    }
  if (!fx || !fy || !fz) throw std::runtime_error("the cloud has no x, y and z fields");
  const std::uint64_t width = m.width, height = m.height, step = m.point_step, row = m.row_step;
  if (width * step > row && height > 0)
    throw std::runtime_error("row_step " + std::to_string(row) + " is shorter than width x point_step");
  if (height > 0 && (height - 1) * row + width * step > m.data.size())
    throw std::runtime_error("the data (" + std::to_string(m.data.size()) + " bytes) is shorter than its layout (" +
                             std::to_string(height) + " x " + std::to_string(width) + " points)");
  points.clear();
  points.reserve(width * height);
  if (raw_time) raw_time->clear();
  const bool big = m.is_bigendian;
  for (std::uint64_t r = 0; r < height; ++r)
    for (std::uint64_t c = 0; c < width; ++c) {
      const std::uint8_t* p = m.data.data() + r * row + c * step;
      io::PointXYZI q;
      q.x = static_cast<float>(fieldValue(p + fx->offset, fx->datatype, big));
      q.y = static_cast<float>(fieldValue(p + fy->offset, fy->datatype, big));
      q.z = static_cast<float>(fieldValue(p + fz->offset, fz->datatype, big));
      q.intensity = fi ? static_cast<float>(fieldValue(p + fi->offset, fi->datatype, big)) : 0.0f;
      points.push_back(q);
      if (raw_time && ft) raw_time->push_back(fieldValue(p + ft->offset, ft->datatype, big));
    }
}

}  // namespace

std::vector<BagTopic> bagTopics(const std::string& path) {
  ::rosbag::Bag bag;
  openBag(bag, path);
  ::rosbag::View view(bag);
  std::vector<BagTopic> topics;
  for (const ::rosbag::ConnectionInfo* c : view.getConnections()) {
    auto it = std::find_if(topics.begin(), topics.end(), [&](const BagTopic& t) { return t.name == c->topic; });
    if (it == topics.end()) topics.push_back({c->topic, c->datatype, 0});
  }
  for (BagTopic& t : topics) t.messages = ::rosbag::View(bag, ::rosbag::TopicQuery(t.name)).size();
  std::sort(topics.begin(), topics.end(), [](const BagTopic& a, const BagTopic& b) { return a.name < b.name; });
  return topics;
}

struct BagScanSource::Impl {
  std::string path, topic;
  ::rosbag::Bag bag;
  std::unique_ptr<::rosbag::View> view;
  std::vector<::rosbag::MessageInstance> messages;
  frontend::ScanList list;
};

BagScanSource::BagScanSource(const std::string& path, const std::string& topic) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->topic = chooseTopic(path, topic, kCloudType, "--topic");
  openBag(impl_->bag, path);
  impl_->view = std::make_unique<::rosbag::View>(impl_->bag, ::rosbag::TopicQuery(impl_->topic));
  // Header stamps need the messages: one pass here, and each is read again when mapped.
  for (const ::rosbag::MessageInstance& m : *impl_->view) {
    const size_t k = impl_->messages.size();
    impl_->messages.push_back(m);
    frontend::ScanFile f;
    f.name = impl_->topic + "[" + std::to_string(k) + "]";
    try {
      const auto cloud = m.instantiate<sensor_msgs::PointCloud2>();
      f.time = cloud ? stampSeconds(cloud->header.stamp) : stampSeconds(m.getTime());
    } catch (const std::exception&) {
      f.time = stampSeconds(m.getTime());  // unreadable: skipped when mapped, with the reason
    }
    impl_->list.files.push_back(f);
  }
  impl_->list.time_source = "header stamps of " + impl_->topic;
}

BagScanSource::~BagScanSource() = default;

const frontend::ScanList& BagScanSource::scans() const { return impl_->list; }
const std::string& BagScanSource::topic() const { return impl_->topic; }
std::string BagScanSource::description() const { return "topic " + impl_->topic + " of '" + impl_->path + "'"; }

bool BagScanSource::read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const {
  std::vector<io::PointXYZI> points;
  std::vector<double> raw_time;
  try {
    const auto message = impl_->messages.at(index).instantiate<sensor_msgs::PointCloud2>();
    if (!message) throw std::runtime_error("not a PointCloud2 message");
    decode(*message, points, time ? &raw_time : nullptr);
  } catch (const std::exception& e) {
    error = e.what();
    cloud.clear();
    return false;
  }
  return frontend::toScan(points, raw_time, cloud, error, time);
}

BagFixes readBagFixes(const std::string& path, const std::string& topic, double default_sigma_h,
                      double default_sigma_v) {
  const std::string chosen = chooseTopic(path, topic, kFixType, "--gnss-topic");
  ::rosbag::Bag bag;
  openBag(bag, path);
  BagFixes out;
  int k = 0, unknown_covariance = 0;
  for (const ::rosbag::MessageInstance& m : ::rosbag::View(bag, ::rosbag::TopicQuery(chosen))) {
    const std::string where = chosen + "[" + std::to_string(k++) + "]";
    sensor_msgs::NavSatFix::ConstPtr fix;
    try {
      fix = m.instantiate<sensor_msgs::NavSatFix>();
    } catch (const std::exception& e) {
      out.file.skipped.push_back(where + ": " + e.what());
      continue;
    }
    if (!fix) continue;
    io::GeodeticFix g;
    g.time = stampSeconds(fix->header.stamp);
    g.lat = fix->latitude, g.lon = fix->longitude, g.alt = fix->altitude;
    g.line = k;
    if (fix->status.status < sensor_msgs::NavSatStatus::STATUS_FIX) {
      out.file.skipped.push_back(where + ": status NO_FIX");
      continue;
    }
    const std::string problem = io::geodeticProblem(g.lat, g.lon, g.alt);
    if (!problem.empty()) {
      out.file.skipped.push_back(where + ": " + problem);
      continue;
    }
    const auto& c = fix->position_covariance;
    if (fix->position_covariance_type == sensor_msgs::NavSatFix::COVARIANCE_TYPE_UNKNOWN) {
      g.sigma_h = default_sigma_h, g.sigma_v = default_sigma_v;
      ++unknown_covariance;
    } else {
      g.sigma_h = std::sqrt(0.5 * (c[0] + c[4]));
      g.sigma_v = std::sqrt(c[8]);
    }
    if (!(g.sigma_h > 0) || !(g.sigma_v > 0) || !std::isfinite(g.sigma_h) || !std::isfinite(g.sigma_v)) {
      out.file.skipped.push_back(where + ": the position covariance is not positive");
      continue;
    }
    out.file.fixes.push_back(g);
  }
  if (unknown_covariance > 0)
    out.warnings.push_back(std::to_string(unknown_covariance) + " fixes of " + chosen + " have no covariance: sigma " +
                           std::to_string(default_sigma_h) + " m horizontal, " + std::to_string(default_sigma_v) +
                           " m vertical assumed");
  return out;
}

}  // namespace barymap::rosbag
