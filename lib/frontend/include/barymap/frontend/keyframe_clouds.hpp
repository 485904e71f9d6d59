// Front end: the keyframes' map-resolution clouds, which are needed only when the map is
// assembled. Kept in memory, or spilled (scale.spill_map_clouds) to one temporary file per
// tracker, unlinked as soon as it is open so that nothing is left behind, and read back one at
// a time by the map assembly.
#pragma once

#include <barymap/frontend/scan_source.hpp>

#include <cstdint>
#include <memory>
#include <vector>

namespace barymap::frontend {

// The temporary file spilled clouds wait in (scale.spill_*): opaque here, defined by the library.
class SpillFile;

class KeyframeClouds {
 public:
  // Spills every cloud added from now on.
  void spill();
  void push_back(const Cloud::Ptr& cloud);
  // A cloud of `points` points already stored at `offset` of `file` (packed, as spilled).
  void push_back(const std::shared_ptr<SpillFile>& file, std::uint64_t offset, std::uint64_t points);
  // Entry k of `other`, without reading a spilled cloud back.
  void append(const KeyframeClouds& other, size_t k);
  // Cloud k (read back from the file when spilled); throws std::runtime_error if it cannot be.
  Cloud::Ptr operator[](size_t k) const;
  // The same without a new cloud each time: the one in memory, or `scratch` read back into
  // (reusing its buffer, for passes that read every cloud several times).
  const Cloud& read(size_t k, Cloud& scratch) const;
  // Where cloud k lies when it was spilled or is read in place (null file when in memory).
  struct Location {
    std::shared_ptr<const SpillFile> file;
    std::uint64_t offset = 0, points = 0;
  };
  Location location(size_t k) const;
  size_t size() const { return entries_.size(); }
  bool empty() const { return entries_.empty(); }

 private:
  struct Entry {
    Cloud::Ptr cloud;                 // in memory, or null when spilled
    std::shared_ptr<SpillFile> file;  // where it was spilled
    std::uint64_t offset = 0, points = 0;
  };
  std::vector<Entry> entries_;
  std::shared_ptr<SpillFile> spill_;
};

}  // namespace barymap::frontend
