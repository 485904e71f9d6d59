// ROS 1 bags: PointCloud2 scans and NavSatFix fixes, through rosbag_storage.
#include <barymap/io/ros_messages.hpp>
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
// Livox's own point list (livox_ros_driver, as FAST-LIO records it, and livox_ros_driver2).
const std::vector<std::string> kLivoxTypes = {"livox_ros_driver/CustomMsg", "livox_ros_driver2/CustomMsg"};
constexpr const char* kFixType = "sensor_msgs/NavSatFix";

void openBag(::rosbag::Bag& bag, const std::string& path) {
  try {
    bag.open(path, ::rosbag::bagmode::Read);
  } catch (const ::rosbag::BagException& e) {
    throw std::runtime_error("'" + path + "' is not a readable ROS 1 bag: " + e.what());
  }
}

std::string chooseTopic(const std::string& path, const std::string& wanted, const std::vector<std::string>& types,
                        const char* option) {
  return io::chooseTopic(bagTopics(path), path, wanted, types, option);
}

// The serialized bytes of a message of a type barymap has no ROS header for.
std::vector<std::uint8_t> rawBytes(const ::rosbag::MessageInstance& m) {
  std::vector<std::uint8_t> bytes(m.size());
  ros::serialization::OStream out(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
  m.write(out);
  return bytes;
}

// ROS 1 serialization: little-endian, packed, every read bounded by the message.
class Ros1Reader {
 public:
  explicit Ros1Reader(const std::vector<std::uint8_t>& b) : b_(b) {}
  template <class T>
  T get() {
    T v;
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
    return v;
  }
  const std::uint8_t* take(std::size_t n) {
    if (n > b_.size() - pos_)
      throw std::runtime_error("the message ends at byte " + std::to_string(b_.size()) + ", inside a field at byte " +
                               std::to_string(pos_));
    const std::uint8_t* p = b_.data() + pos_;
    pos_ += n;
    return p;
  }
  std::size_t left() const { return b_.size() - pos_; }
  std::uint32_t u32() { return get<std::uint32_t>(); }
  float f32() { return get<float>(); }
  std::uint8_t u8() { return get<std::uint8_t>(); }

 private:
  const std::vector<std::uint8_t>& b_;
  std::size_t pos_ = 0;
};

// A Livox CustomMsg's header stamp (after the header's seq).
double livoxStamp(const std::vector<std::uint8_t>& bytes) {
  Ros1Reader r(bytes);
  r.get<std::uint32_t>();
  const auto sec = r.get<std::uint32_t>();
  const auto nsec = r.get<std::uint32_t>();
  return static_cast<double>(sec) + 1e-9 * static_cast<double>(nsec);
}

// Livox CustomMsg: header, timebase, point_num, lidar_id, rsvd[3], then points of offset_time
// (ns from the time base), x y z float32, reflectivity, tag, line.
void decodeLivox(const std::vector<std::uint8_t>& bytes, std::vector<io::PointXYZI>& points,
                 std::vector<double>* raw_time) {
  Ros1Reader r(bytes);
  r.take(12);
  r.take(r.get<std::uint32_t>());  // frame_id
  r.take(8 + 4 + 1 + 3);
  const auto n = r.get<std::uint32_t>();
  if (n > r.left() / 19) throw std::runtime_error("the message holds fewer than its " + std::to_string(n) + " points");
  io::readLivoxPoints(r, n, points, raw_time);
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
  bool livox = false;
  ::rosbag::Bag bag;
  std::unique_ptr<::rosbag::View> view;
  std::vector<::rosbag::MessageInstance> messages;
  frontend::ScanList list;
};

BagScanSource::BagScanSource(const std::string& path, const std::string& topic) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  std::vector<std::string> types = kLivoxTypes;
  types.insert(types.begin(), kCloudType);
  impl_->topic = chooseTopic(path, topic, types, "--topic");
  openBag(impl_->bag, path);
  impl_->view = std::make_unique<::rosbag::View>(impl_->bag, ::rosbag::TopicQuery(impl_->topic));
  // Header stamps need the messages: one pass here, and each is read again when mapped.
  for (const ::rosbag::MessageInstance& m : *impl_->view) {
    const size_t k = impl_->messages.size();
    impl_->messages.push_back(m);
    impl_->livox = m.getDataType() != kCloudType;
    frontend::ScanFile f;
    f.name = impl_->topic + "[" + std::to_string(k) + "]";
    try {
      if (impl_->livox) {
        f.time = livoxStamp(rawBytes(m));
      } else {
        const auto cloud = m.instantiate<sensor_msgs::PointCloud2>();
        f.time = cloud ? stampSeconds(cloud->header.stamp) : stampSeconds(m.getTime());
      }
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
    const ::rosbag::MessageInstance& m = impl_->messages.at(index);
    if (impl_->livox) {
      decodeLivox(rawBytes(m), points, time ? &raw_time : nullptr);
    } else {
      const auto message = m.instantiate<sensor_msgs::PointCloud2>();
      if (!message) throw std::runtime_error("not a PointCloud2 message");
      decode(*message, points, time ? &raw_time : nullptr);
    }
  } catch (const std::exception& e) {
    error = e.what();
    cloud.clear();
    return false;
  }
  return frontend::toScan(points, raw_time, cloud, error, time);
}

BagFixes readBagFixes(const std::string& path, const std::string& topic, double default_sigma_h,
                      double default_sigma_v) {
  const std::string chosen = chooseTopic(path, topic, {kFixType}, "--gnss-topic");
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
