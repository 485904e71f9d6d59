// Front end (internal): an unlinked temporary file that keyframe clouds (map clouds,
// keyframe_clouds.hpp; registration clouds, keyframe_graph.hpp) and the map's tiles
// (map_export.hpp) wait in, so that nothing is left behind.
#pragma once

#include <barymap/frontend/scan_source.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace barymap::frontend {

// Appended to by one thread, read at any offset by any thread (pread/pwrite keep no shared
// position). In $TMPDIR, else /tmp. Or an existing file read in place (a fragment's clouds,
// which are laid out as spilled clouds are).
class SpillFile {
 public:
  // For the error messages: `contents`, what waits in the file ("keyframe clouds"), and
  // `setting`, the setting that turns this spilling off ("scale.spill_map_clouds=false").
  SpillFile(std::string contents, std::string setting);
  // `path` opened to be read only; std::runtime_error when it cannot be.
  static std::shared_ptr<SpillFile> existing(const std::string& path);
  ~SpillFile();
  SpillFile(const SpillFile&) = delete;
  SpillFile& operator=(const SpillFile&) = delete;

  // Writes `bytes` at the end and returns where; throws std::runtime_error when the write fails.
  std::uint64_t append(const void* data, std::uint64_t bytes);
  void read(void* data, std::uint64_t bytes, std::uint64_t at) const;

  // Points are stored packed, x y z intensity as four floats (PointT in memory is padded to
  // twice that): appended at the end, returning where, and read back into a cloud.
  static constexpr std::uint64_t kPackedPointBytes = 16;
  std::uint64_t appendPoints(const Cloud& cloud);
  void readPoints(Cloud& cloud, std::uint64_t points, std::uint64_t at) const;

  // The file read in place (existing()); empty for a temporary one.
  const std::string& path() const { return path_; }

 private:
  SpillFile() = default;
  std::string contents_ = "keyframe clouds";
  std::string setting_;
  int fd_ = -1;
  std::uint64_t end_ = 0;
  std::string path_;  // of an existing file (read only), empty for a temporary one
};

}  // namespace barymap::frontend
