// Tests: ROS 2 bag files built byte by byte from the MCAP specification and CDR, to say exactly
// what is in them (hostile inputs, fuzz seeds): records, chunks (none, zstd or lz4 compressed),
// a summary with chunk indexes and statistics, and the CDR of PointCloud2 and NavSatFix.
#pragma once

#include <lz4frame.h>
#include <zstd.h>

#include <cstdint>
#include <string>
#include <vector>

namespace barymap::test {

struct Bytes {
  std::string s;
  template <class T>
  Bytes& put(T v) {
    s.append(reinterpret_cast<const char*>(&v), sizeof v);
    return *this;
  }
  Bytes& str(const std::string& v) {
    put(static_cast<std::uint32_t>(v.size()));
    s += v;
    return *this;
  }
  Bytes& record(std::uint8_t op, const Bytes& content) {
    put(op).put(static_cast<std::uint64_t>(content.s.size()));
    s += content.s;
    return *this;
  }
  Bytes& align(size_t n) {  // CDR: from the end of the 4-byte encapsulation header
    while ((s.size() - 4) % n) s += '\0';
    return *this;
  }
};

inline const std::string kMcapMagic("\x89MCAP0\r\n", 8);

struct McapMessage {
  std::uint16_t channel = 1;
  std::string payload;
};

struct McapLayout {
  bool chunked = false;
  std::string compression;  // "", "zstd" or "lz4" (chunked only)
  bool summary = false;     // channels, chunk indexes and statistics after the data
};

// An MCAP file: channel k (1-based) is `topics[k-1]` of type `types[k-1]`, then the messages.
inline std::string mcapFile(const std::vector<std::string>& topics, const std::vector<std::string>& types,
                            const std::vector<McapMessage>& messages, const McapLayout& layout = {}) {
  Bytes defs;
  for (size_t k = 0; k < topics.size(); ++k) {
    const auto id = static_cast<std::uint16_t>(k + 1);
    defs.record(0x03, Bytes().put(id).str(types[k]).str("ros2msg").str(""));
    defs.record(0x04, Bytes().put(id).put(id).str(topics[k]).str("cdr").put(std::uint32_t{0}));
  }
  Bytes body;
  std::uint64_t t = 1'000'000'000;
  std::vector<std::uint64_t> counts(topics.size() + 1, 0);
  for (const McapMessage& m : messages) {
    Bytes r;
    r.put(m.channel).put(std::uint32_t{0}).put(t).put(t);
    r.s += m.payload;
    body.record(0x05, r);
    ++counts[m.channel < counts.size() ? m.channel : 0];
    t += 100'000'000;
  }
  Bytes f;
  f.s = kMcapMagic;
  f.record(0x01, Bytes().str("ros2").str("barymap tests"));
  std::uint64_t chunk_at = 0, chunk_length = 0;
  if (layout.chunked) {
    const std::string raw = defs.s + body.s;
    std::string packed = raw;
    if (layout.compression == "zstd") {
      packed.resize(ZSTD_compressBound(raw.size()));
      packed.resize(ZSTD_compress(packed.data(), packed.size(), raw.data(), raw.size(), 3));
    } else if (layout.compression == "lz4") {
      packed.resize(LZ4F_compressFrameBound(raw.size(), nullptr));
      packed.resize(LZ4F_compressFrame(packed.data(), packed.size(), raw.data(), raw.size(), nullptr));
    }
    Bytes chunk;
    chunk.put(std::uint64_t{1'000'000'000}).put(t).put(static_cast<std::uint64_t>(raw.size())).put(std::uint32_t{0});
    chunk.str(layout.compression).put(static_cast<std::uint64_t>(packed.size()));
    chunk.s += packed;
    chunk_at = f.s.size();
    f.record(0x06, chunk);
    chunk_length = f.s.size() - chunk_at;
  } else {
    f.s += defs.s + body.s;
  }
  f.record(0x0F, Bytes().put(std::uint32_t{0}));
  std::uint64_t summary_at = 0;
  if (layout.summary) {
    summary_at = f.s.size();
    f.s += defs.s;
    if (layout.chunked) {
      Bytes offsets;  // channel -> message index offset (none written: 0)
      for (size_t k = 0; k < topics.size(); ++k) offsets.put(static_cast<std::uint16_t>(k + 1)).put(std::uint64_t{0});
      Bytes index;
      index.put(std::uint64_t{1'000'000'000}).put(t).put(chunk_at).put(chunk_length);
      index.put(static_cast<std::uint32_t>(offsets.s.size()));
      index.s += offsets.s;
      index.put(std::uint64_t{0}).str(layout.compression).put(std::uint64_t{0}).put(std::uint64_t{0});
      f.record(0x08, index);
    }
    Bytes by_channel;
    for (size_t k = 1; k < counts.size(); ++k) by_channel.put(static_cast<std::uint16_t>(k)).put(counts[k]);
    Bytes stats;
    stats.put(static_cast<std::uint64_t>(messages.size())).put(static_cast<std::uint16_t>(topics.size()));
    stats.put(static_cast<std::uint32_t>(topics.size())).put(std::uint32_t{0}).put(std::uint32_t{0});
    stats.put(static_cast<std::uint32_t>(layout.chunked ? 1 : 0)).put(std::uint64_t{1'000'000'000}).put(t);
    stats.put(static_cast<std::uint32_t>(by_channel.s.size()));
    stats.s += by_channel.s;
    f.record(0x0B, stats);
  }
  f.record(0x02, Bytes().put(summary_at).put(std::uint64_t{0}).put(std::uint32_t{0}));
  f.s += kMcapMagic;
  return f.s;
}

// A one-topic file of /points of `type`.
inline std::string mcapFile(const std::string& type, const std::vector<std::string>& payloads,
                            const McapLayout& layout = {}) {
  std::vector<McapMessage> messages;
  for (const std::string& p : payloads) messages.push_back({1, p});
  return mcapFile({"/points"}, {type}, messages, layout);
}

// Little-endian CDR of a PointCloud2 of `n` points x y z float32 with `data_bytes` of data
// (floats 0..6 repeating), stamped 5 s.
inline std::string cdrCloud(std::uint32_t n, std::uint32_t data_bytes, std::uint32_t row_step,
                            const std::string& frame = "l") {
  Bytes c;
  c.s = std::string("\0\x01\0\0", 4);
  c.put(std::int32_t{5}).put(std::uint32_t{0}).str(frame + '\0').align(4);
  c.put(std::uint32_t{1}).put(n).put(std::uint32_t{3});
  const char* names[3] = {"x", "y", "z"};
  for (std::uint32_t k = 0; k < 3; ++k) {
    c.str(std::string(names[k]) + '\0').align(4);
    c.put(4 * k).put(std::uint8_t{7}).align(4).put(std::uint32_t{1});
  }
  c.put(std::uint8_t{0}).align(4);
  c.put(std::uint32_t{12}).put(row_step).put(data_bytes);
  for (std::uint32_t k = 0; k < data_bytes / 4; ++k) c.put(static_cast<float>(k % 7));
  c.put(std::uint8_t{1});
  return c.s;
}

// Little-endian CDR of a NavSatFix with a diagonal covariance.
inline std::string cdrFix(double time, double lat, double lon, double alt, double sigma) {
  Bytes c;
  c.s = std::string("\0\x01\0\0", 4);
  c.put(static_cast<std::int32_t>(time)).put(std::uint32_t{0}).str(std::string("gps") + '\0');
  c.put(std::int8_t{0}).align(2).put(std::uint16_t{1}).align(8);
  c.put(lat).put(lon).put(alt);
  for (int k = 0; k < 9; ++k) c.put(k % 4 == 0 ? sigma * sigma : 0.0);
  c.put(std::uint8_t{2});
  return c.s;
}

}  // namespace barymap::test
