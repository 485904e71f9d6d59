// A rosbag2 bag: its files from metadata.yaml (or, when a recording stopped before writing it,
// the storage files in the folder), messages merged across files in recording order.
#include <barymap/io/scan_readers.hpp>
#include <barymap/rosbag2/bag_source.hpp>

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <stdexcept>

#include "cdr.hpp"
#include "storage.hpp"

namespace barymap::rosbag2 {

namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kScanTypes = {"sensor_msgs/msg/PointCloud2", "livox_ros_driver2/msg/CustomMsg",
                                             "livox_ros_driver/msg/CustomMsg"};
const std::vector<std::string> kFixTypes = {"sensor_msgs/msg/NavSatFix"};

bool isStorageFile(const fs::path& p) {
  const std::string ext = io::lowerExtension(p.string());
  return ext == ".mcap" || ext == ".db3";
}

struct Bag {
  std::string path;
  std::vector<std::unique_ptr<detail::Storage>> files;
  bool message_compressed = false;  // rosbag2's "MESSAGE" compression: each payload a zstd frame

  explicit Bag(const std::string& p) : path(p) {
    std::vector<fs::path> names;
    if (!fs::is_directory(p)) {
      names.push_back(p);
    } else if (fs::exists(fs::path(p) / "metadata.yaml")) {
      YAML::Node info;
      try {
        info = YAML::LoadFile((fs::path(p) / "metadata.yaml").string())["rosbag2_bagfile_information"];
      } catch (const YAML::Exception& e) {
        throw std::runtime_error("'" + p + "/metadata.yaml' is not readable YAML: " + e.what());
      }
      if (!info) throw std::runtime_error("'" + p + "/metadata.yaml' is not a rosbag2 metadata file");
      const std::string mode = info["compression_mode"] ? info["compression_mode"].as<std::string>() : "";
      const std::string format = info["compression_format"] ? info["compression_format"].as<std::string>() : "";
      if (mode == "FILE")
        throw std::runtime_error("'" + p + "' is compressed file by file (" + format +
                                 "): decompress its files first (zstd -d) and list them in metadata.yaml, or "
                                 "record with MCAP's own chunk compression");
      if (mode == "MESSAGE" && format != "zstd")
        throw std::runtime_error("'" + p + "' compresses its messages with '" + format + "'; barymap reads zstd");
      message_compressed = mode == "MESSAGE";
      for (const YAML::Node& f : info["relative_file_paths"]) names.push_back(fs::path(p) / f.as<std::string>());
    } else {
      for (const fs::directory_entry& e : fs::directory_iterator(p))
        if (isStorageFile(e.path())) names.push_back(e.path());
      std::sort(names.begin(), names.end(),
                [](const fs::path& a, const fs::path& b) { return frontend::naturalLess(a.string(), b.string()); });
    }
    if (names.empty()) throw std::runtime_error("'" + p + "' has no .mcap or .db3 file");
    for (const fs::path& n : names) {
      const std::string ext = io::lowerExtension(n.string());
      if (ext == ".mcap")
        files.push_back(detail::openMcap(n.string()));
      else if (ext == ".db3")
        files.push_back(detail::openDb3(n.string()));
      else
        throw std::runtime_error("'" + n.string() + "' is neither an .mcap nor a .db3 file");
    }
  }

  std::vector<io::BagTopic> topics() const {
    std::vector<io::BagTopic> all;
    for (const auto& f : files)
      for (const io::BagTopic& t : f->topics()) {
        auto it = std::find_if(all.begin(), all.end(), [&](const io::BagTopic& a) { return a.name == t.name; });
        if (it == all.end())
          all.push_back(t);
        else
          it->messages += t.messages;
      }
    std::sort(all.begin(), all.end(), [](const io::BagTopic& a, const io::BagTopic& b) { return a.name < b.name; });
    return all;
  }

  // The payload, decompressed when the bag compresses by message.
  void payload(std::vector<std::uint8_t>& bytes) const {
    if (message_compressed) bytes = detail::zstdDecompress(bytes.data(), bytes.size(), 0, std::uint64_t{1} << 32);
  }

  std::vector<std::string> warnings() const {
    std::vector<std::string> out;
    for (const auto& f : files)
      for (const std::string& w : f->warnings)
        if (std::find(out.begin(), out.end(), w) == out.end()) out.push_back(w);
    return out;
  }
};

struct Entry {
  size_t file;
  detail::MessagePlace place;
  std::uint64_t log_time;
};

// Every message of `topic` in recording order across files (stable within a file).
template <class F>
std::vector<Entry> entriesOf(Bag& bag, const std::string& topic, F&& each) {
  std::vector<Entry> entries;
  for (size_t k = 0; k < bag.files.size(); ++k)
    bag.files[k]->forEach({topic}, [&](const std::string&, const detail::MessagePlace& place, std::uint64_t log_time,
                                       const std::uint8_t* data, size_t size) {
      entries.push_back({k, place, log_time});
      each(data, size);
    });
  return entries;
}

}  // namespace

bool isBag(const std::string& path) {
  if (!fs::is_directory(path)) return isStorageFile(path);
  if (fs::exists(fs::path(path) / "metadata.yaml")) return true;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(path, ec))
    if (isStorageFile(e.path())) return true;
  return false;
}

std::vector<io::BagTopic> bagTopics(const std::string& path) { return Bag(path).topics(); }

struct BagScanSource::Impl {
  Bag bag;
  std::string topic, type;
  std::vector<Entry> entries;
  frontend::ScanList list;
  mutable std::mutex mutex;  // the storages cache their last chunk
  explicit Impl(const std::string& path) : bag(path) {}
};

BagScanSource::BagScanSource(const std::string& path, const std::string& topic) : impl_(std::make_unique<Impl>(path)) {
  Impl& m = *impl_;
  const std::vector<io::BagTopic> topics = m.bag.topics();
  try {
    m.topic = io::chooseTopic(topics, path, topic, kScanTypes, "--topic");
  } catch (const std::invalid_argument& e) {
    const std::vector<std::string> damaged = m.bag.warnings();  // a topic list cut short says why
    if (damaged.empty()) throw;
    throw std::invalid_argument(std::string(e.what()) + "; reading it: " + damaged.front());
  }
  for (const io::BagTopic& t : topics)
    if (t.name == m.topic) m.type = t.type;
  // Header stamps need the messages: one pass here (a chunk at a time), each read again when mapped.
  std::vector<double> stamps;
  std::vector<std::uint8_t> buffer;
  m.entries = entriesOf(m.bag, m.topic, [&](const std::uint8_t* data, size_t size) {
    try {
      if (m.bag.message_compressed) {
        buffer.assign(data, data + size);
        m.bag.payload(buffer);
        data = buffer.data(), size = buffer.size();
      }
      stamps.push_back(detail::headerStamp(data, size));
    } catch (const std::exception&) {
      stamps.push_back(-1.0);  // unreadable: skipped when mapped, with the reason
    }
  });
  std::vector<size_t> order(m.entries.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return m.entries[a].log_time < m.entries[b].log_time; });
  std::vector<Entry> sorted;
  for (size_t k : order) {
    sorted.push_back(m.entries[k]);
    frontend::ScanFile f;
    f.name = m.topic + "[" + std::to_string(sorted.size() - 1) + "]";
    f.time = stamps[k] >= 0 ? stamps[k] : 1e-9 * static_cast<double>(m.entries[k].log_time);
    m.list.files.push_back(f);
  }
  m.entries = std::move(sorted);
  m.list.time_source = "header stamps of " + m.topic;
  // What could not be read is lost input: listed as skipped, so the run says it is partial.
  for (const std::string& w : m.bag.warnings()) {
    m.list.warnings.push_back(w);
    m.list.skipped_entries.emplace_back(m.bag.path, w);
  }
}

BagScanSource::~BagScanSource() = default;

const frontend::ScanList& BagScanSource::scans() const { return impl_->list; }
const std::string& BagScanSource::topic() const { return impl_->topic; }
std::string BagScanSource::description() const { return "topic " + impl_->topic + " of '" + impl_->bag.path + "'"; }

bool BagScanSource::read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const {
  std::vector<io::PointXYZI> points;
  std::vector<double> raw_time;
  try {
    std::vector<std::uint8_t> bytes;
    {
      std::lock_guard<std::mutex> lock(impl_->mutex);
      const Entry& e = impl_->entries.at(index);
      impl_->bag.files[e.file]->read(e.place, bytes);
    }
    impl_->bag.payload(bytes);
    if (impl_->type == kScanTypes[0])
      detail::decodePointCloud2(bytes.data(), bytes.size(), points, time ? &raw_time : nullptr);
    else
      detail::decodeLivoxCustom(bytes.data(), bytes.size(), points, time ? &raw_time : nullptr);
  } catch (const std::exception& e) {
    error = e.what();
    cloud.clear();
    return false;
  }
  return frontend::toScan(points, raw_time, cloud, error, time);
}

BagFixes readBagFixes(const std::string& path, const std::string& topic, double default_sigma_h,
                      double default_sigma_v) {
  Bag bag(path);
  const std::string chosen = io::chooseTopic(bag.topics(), path, topic, kFixTypes, "--gnss-topic");
  struct Timed {
    std::uint64_t log_time;
    io::GeodeticFix fix;
    std::string problem;
    bool assumed;
  };
  std::vector<Timed> all;
  std::vector<std::uint8_t> buffer;
  for (const auto& file : bag.files)
    file->forEach({chosen}, [&](const std::string&, const detail::MessagePlace&, std::uint64_t log_time,
                                const std::uint8_t* data, size_t size) {
      Timed t{log_time, {}, "", false};
      try {
        buffer.assign(data, data + size);
        bag.payload(buffer);
        t.problem = io::toGeodeticFix(detail::decodeNavSatFix(buffer.data(), buffer.size()), default_sigma_h,
                                      default_sigma_v, t.fix, &t.assumed);
      } catch (const std::exception& e) {
        t.problem = e.what();
      }
      all.push_back(t);
    });
  std::stable_sort(all.begin(), all.end(), [](const Timed& a, const Timed& b) { return a.log_time < b.log_time; });
  BagFixes out;
  int unknown_covariance = 0;
  for (size_t k = 0; k < all.size(); ++k) {
    if (!all[k].problem.empty()) {
      out.file.skipped.push_back(chosen + "[" + std::to_string(k) + "]: " + all[k].problem);
      continue;
    }
    all[k].fix.line = static_cast<int>(k + 1);
    unknown_covariance += all[k].assumed;
    out.file.fixes.push_back(all[k].fix);
  }
  if (unknown_covariance > 0)
    out.warnings.push_back(io::assumedSigmaWarning(unknown_covariance, chosen, default_sigma_h, default_sigma_v));
  for (const std::string& w : bag.warnings()) out.warnings.push_back(w);
  return out;
}

}  // namespace barymap::rosbag2
