// libFuzzer harnesses (rosbag2 storages): an input opened as one storage, then its topics and
// every message of every topic, each read again by its place and decoded as a cloud.
#pragma once

#include "cdr.hpp"
#include "harness.hpp"
#include "storage.hpp"

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace barymap::fuzz {

using OpenStorage = std::function<std::unique_ptr<rosbag2::detail::Storage>(const std::string& path)>;

// `same_size_again`: a message read again by its place must have the size it had.
inline void readEveryMessage(const std::uint8_t* data, std::size_t size, const std::string& extension,
                             const OpenStorage& open, bool same_size_again) {
  namespace d = rosbag2::detail;
  try {
    const auto storage = open(asFile(data, size, extension));
    std::vector<std::string> names;
    for (const io::BagTopic& t : storage->topics()) names.push_back(t.name);
    std::vector<io::PointXYZI> points;
    std::vector<double> time;
    storage->forEach(names, [&](const std::string&, const d::MessagePlace& place, std::uint64_t, const std::uint8_t* m,
                                std::size_t n) {
      std::vector<std::uint8_t> again;
      try {
        storage->read(place, again);
        if (same_size_again && again.size() != n) __builtin_trap();
        d::decodePointCloud2(m, n, points, &time);
      } catch (const std::exception&) {
      }
    });
  } catch (const std::exception&) {
  }
}

}  // namespace barymap::fuzz
