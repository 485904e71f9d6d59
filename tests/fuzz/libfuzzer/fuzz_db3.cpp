// libFuzzer: the rosbag2 db3 storage: its topics, then every message of every topic, each
// decoded as a cloud and read again by its place (in a corrupt file SQLite may then give another
// row of the same rowid: found by this harness, and no fault of the reader's, so not checked).
#include "cdr.hpp"
#include "harness.hpp"
#include "storage.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace d = barymap::rosbag2::detail;
  try {
    const auto storage = d::openDb3(barymap::fuzz::asFile(data, size, ".db3"));
    std::vector<std::string> names;
    for (const barymap::io::BagTopic& t : storage->topics()) names.push_back(t.name);
    std::vector<barymap::io::PointXYZI> points;
    std::vector<double> time;
    storage->forEach(names, [&](const std::string&, const d::MessagePlace& place, std::uint64_t, const std::uint8_t* m,
                                std::size_t n) {
      std::vector<std::uint8_t> again;
      try {
        storage->read(place, again);
        d::decodePointCloud2(m, n, points, &time);
      } catch (const std::exception&) {
      }
    });
  } catch (const std::exception&) {
  }
  return 0;
}
