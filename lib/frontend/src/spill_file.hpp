// Front end (internal): an unlinked temporary file that keyframe clouds wait in (map clouds,
// keyframe_clouds.hpp; registration clouds, keyframe_graph.hpp), so that nothing is left behind.
#pragma once

#include <cstdint>
#include <string>

namespace barymap::frontend {

// Appended to by one thread, read at any offset by any thread (pread/pwrite keep no shared
// position). In $TMPDIR, else /tmp.
class SpillFile {
 public:
  // `setting`: the configuration key that turns this spilling off, for the error messages.
  explicit SpillFile(std::string setting);
  ~SpillFile();
  SpillFile(const SpillFile&) = delete;
  SpillFile& operator=(const SpillFile&) = delete;

  // Writes `bytes` at the end and returns where; throws std::runtime_error when the write fails.
  std::uint64_t append(const void* data, std::uint64_t bytes);
  void read(void* data, std::uint64_t bytes, std::uint64_t at) const;

 private:
  std::string setting_;
  int fd_ = -1;
  std::uint64_t end_ = 0;
};

}  // namespace barymap::frontend
