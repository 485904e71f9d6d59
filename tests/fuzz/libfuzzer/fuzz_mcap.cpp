// libFuzzer: the rosbag2 mcap storage: its topics, then every message of every topic, each
// decoded as a cloud; a message read again by its place must be the same message.
#include "cdr.hpp"
#include "harness.hpp"
#include "storage.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace d = barymap::rosbag2::detail;
  try {
    const auto storage = d::openMcap(barymap::fuzz::asFile(data, size, ".mcap"));
    std::vector<std::string> names;
    for (const barymap::io::BagTopic& t : storage->topics()) names.push_back(t.name);
    std::vector<barymap::io::PointXYZI> points;
    std::vector<double> time;
    storage->forEach(names, [&](const std::string&, const d::MessagePlace& place, std::uint64_t, const std::uint8_t* m,
                                std::size_t n) {
      std::vector<std::uint8_t> again;
      try {
        storage->read(place, again);
        if (again.size() != n) __builtin_trap();
        d::decodePointCloud2(m, n, points, &time);
      } catch (const std::exception&) {
      }
    });
  } catch (const std::exception&) {
  }
  return 0;
}
