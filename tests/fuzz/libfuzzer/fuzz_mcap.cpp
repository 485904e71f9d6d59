// libFuzzer: the rosbag2 mcap storage: its topics, then every message of every topic, each
// decoded as a cloud; a message read again by its place must be the same message.
#include "storage_harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  barymap::fuzz::readEveryMessage(data, size, ".mcap", barymap::rosbag2::detail::openMcap, true);
  return 0;
}
