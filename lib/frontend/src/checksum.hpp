// Front end (internal): XXH64 (Yann Collet's xxHash, 64-bit, seed 0), streamed: the checksums of
// a fragment (its files, scan list, configuration and record layout). A damage check, not a
// signature: four independent accumulators over 8-byte lanes keep up with the disk, where
// byte-serial FNV-1a did not (docs/benchmarks.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace barymap::frontend::detail {

class Xxh64 {
 public:
  // Bytes in any pieces; the digest is the one of their concatenation.
  void update(const char* data, size_t size) {
    total_ += size;
    if (buffered_ > 0) {
      const size_t take = size < 32 - buffered_ ? size : 32 - buffered_;
      std::memcpy(tail_ + buffered_, data, take);
      buffered_ += take, data += take, size -= take;
      if (buffered_ < 32) return;
      stripe(tail_);
      buffered_ = 0;
    }
    for (; size >= 32; data += 32, size -= 32) stripe(data);
    std::memcpy(tail_, data, size);
    buffered_ = size;
  }

  std::uint64_t digest() const {
    std::uint64_t h;
    if (total_ >= 32) {
      h = rotl(v_[0], 1) + rotl(v_[1], 7) + rotl(v_[2], 12) + rotl(v_[3], 18);
      for (std::uint64_t v : v_) h = (h ^ round(0, v)) * kP1 + kP4;
    } else {
      h = kP5;
    }
    h += total_;
    size_t i = 0;
    for (; i + 8 <= buffered_; i += 8) h = rotl(h ^ round(0, load64(tail_ + i)), 27) * kP1 + kP4;
    if (i + 4 <= buffered_) {
      h = rotl(h ^ (static_cast<std::uint64_t>(load32(tail_ + i)) * kP1), 23) * kP2 + kP3;
      i += 4;
    }
    for (; i < buffered_; ++i) h = rotl(h ^ (static_cast<unsigned char>(tail_[i]) * kP5), 11) * kP1;
    h ^= h >> 33;
    h *= kP2;
    h ^= h >> 29;
    h *= kP3;
    h ^= h >> 32;
    return h;
  }

 private:
  static constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ull, kP2 = 0xC2B2AE3D27D4EB4Full, kP3 = 0x165667B19E3779F9ull,
                                 kP4 = 0x85EBCA77C2B2AE63ull, kP5 = 0x27D4EB2F165667C5ull;
  static std::uint64_t rotl(std::uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }
  static std::uint64_t round(std::uint64_t acc, std::uint64_t input) { return rotl(acc + input * kP2, 31) * kP1; }
  // Little-endian loads (the format's byte order; x86 and ARM Linux are little-endian).
  static std::uint64_t load64(const char* p) {
    std::uint64_t v;
    std::memcpy(&v, p, 8);
    return v;
  }
  static std::uint32_t load32(const char* p) {
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
  }
  void stripe(const char* p) {
    for (int k = 0; k < 4; ++k) v_[k] = round(v_[k], load64(p + 8 * k));
  }

  std::uint64_t v_[4] = {kP1 + kP2, kP2, 0, 0ull - kP1};
  std::uint64_t total_ = 0;
  char tail_[32] = {};
  size_t buffered_ = 0;
};

}  // namespace barymap::frontend::detail
