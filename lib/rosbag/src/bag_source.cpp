// ROS 1 bags: PointCloud2 scans and NavSatFix fixes, through rosbag_storage.
#include <barymap/io/ros_messages.hpp>
#include <barymap/rosbag/bag_source.hpp>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/NavSatFix.h>
#include <sensor_msgs/PointCloud2.h>

#include <algorithm>
#include <cmath>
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

std::string chooseTopic(const std::string& path, const std::string& wanted, const std::string& type,
                        const char* option) {
  return io::chooseTopic(bagTopics(path), path, wanted, {type}, option);
}

double stampSeconds(const ros::Time& t) { return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nsec); }

// Points and raw per-point stamps of a cloud message; an error naming what does not fit.
void decode(const sensor_msgs::PointCloud2& m, std::vector<io::PointXYZI>& points, std::vector<double>* raw_time) {
  io::CloudLayout layout;
  layout.height = m.height, layout.width = m.width, layout.point_step = m.point_step, layout.row_step = m.row_step;
  layout.is_bigendian = m.is_bigendian;
  for (const sensor_msgs::PointField& f : m.fields) layout.fields.push_back({f.name, f.offset, f.datatype, f.count});
  io::decodeCloud(layout, m.data.data(), m.data.size(), points, raw_time);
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
    io::NavSatFix n;
    n.time = stampSeconds(fix->header.stamp);
    n.status = fix->status.status;
    n.latitude = fix->latitude, n.longitude = fix->longitude, n.altitude = fix->altitude;
    std::copy(fix->position_covariance.begin(), fix->position_covariance.end(), n.position_covariance);
    n.position_covariance_type = fix->position_covariance_type;
    io::GeodeticFix g;
    g.line = k;
    bool assumed = false;
    const std::string problem = io::toGeodeticFix(n, default_sigma_h, default_sigma_v, g, &assumed);
    if (!problem.empty()) {
      out.file.skipped.push_back(where + ": " + problem);
      continue;
    }
    unknown_covariance += assumed;
    out.file.fixes.push_back(g);
  }
  if (unknown_covariance > 0)
    out.warnings.push_back(io::assumedSigmaWarning(unknown_covariance, chosen, default_sigma_h, default_sigma_v));
  return out;
}

}  // namespace barymap::rosbag
