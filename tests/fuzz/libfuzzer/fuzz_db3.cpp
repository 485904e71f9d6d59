// libFuzzer: the rosbag2 db3 storage: its topics, then every message of every topic, each
// decoded as a cloud and read again by its place (in a corrupt file SQLite may then give another
// row of the same rowid: found by this harness, and no fault of the reader's, so not checked).
#include "storage_harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  barymap::fuzz::readEveryMessage(data, size, ".db3", barymap::rosbag2::detail::openDb3, false);
  return 0;
}
