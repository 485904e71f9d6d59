// The two storages of a rosbag2 bag, MCAP and SQLite, behind one small interface: the topics,
// every message of chosen topics in storage order (a pass that holds one chunk at a time), and
// one message again by the place the pass gave it.
#pragma once

#include <barymap/io/ros_messages.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace barymap::rosbag2::detail {

// Where a message is: an MCAP chunk's file offset and the message's offset in it (or the
// message's file offset when it is in no chunk), or an SQLite row id.
struct MessagePlace {
  std::uint64_t chunk = UINT64_MAX;
  std::uint64_t offset = 0;
};

using MessageVisitor = std::function<void(const std::string& topic, const MessagePlace& place,
                                          std::uint64_t log_time_ns, const std::uint8_t* data, std::size_t size)>;

class Storage {
 public:
  virtual ~Storage() = default;
  // Topics with their types and message counts.
  virtual std::vector<io::BagTopic> topics() = 0;
  // Every message of `topics`, in storage order.
  virtual void forEach(const std::vector<std::string>& topics, const MessageVisitor& visit) = 0;
  virtual void read(const MessagePlace& place, std::vector<std::uint8_t>& out) = 0;
  // What a pass found but could not read (a file cut short, a chunk that does not decompress).
  std::vector<std::string> warnings;
};

// Throw std::runtime_error naming the file when it cannot be opened as one.
std::unique_ptr<Storage> openMcap(const std::string& path);
std::unique_ptr<Storage> openDb3(const std::string& path);

// Bytes of a zstd frame (`expected` bytes once decompressed, or any size when 0, up to `limit`):
// std::runtime_error when the frame is corrupt or decompresses to another size.
std::vector<std::uint8_t> zstdDecompress(const std::uint8_t* data, std::size_t size, std::uint64_t expected,
                                         std::uint64_t limit);

}  // namespace barymap::rosbag2::detail
