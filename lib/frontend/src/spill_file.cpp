// Front end: the temporary file keyframe clouds are spilled to (see spill_file.hpp).
#include "spill_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace barymap::frontend {

SpillFile::SpillFile(std::string setting) : setting_(std::move(setting)) {
  const char* dir = std::getenv("TMPDIR");
  std::string path = std::string(dir && *dir ? dir : "/tmp") + "/barymap_clouds_XXXXXX";
  fd_ = ::mkstemp(path.data());
  if (fd_ < 0)
    throw std::runtime_error("cannot create a temporary file in " + path.substr(0, path.rfind('/')) +
                             " for the keyframe clouds (" + std::strerror(errno) + "): set TMPDIR, or " + setting_ +
                             "=false");
  ::unlink(path.c_str());
}

SpillFile::~SpillFile() { ::close(fd_); }

std::uint64_t SpillFile::append(const void* data, std::uint64_t bytes) {
  const std::uint64_t at = end_;
  for (std::uint64_t done = 0; done < bytes;) {
    const ssize_t n = ::pwrite(fd_, static_cast<const char*>(data) + done, bytes - done, static_cast<off_t>(at + done));
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      throw std::runtime_error(std::string("writing a keyframe cloud to the temporary file failed (") +
                               std::strerror(errno) + "): free space, set TMPDIR, or " + setting_ + "=false");
    }
    done += static_cast<std::uint64_t>(n);
  }
  end_ += bytes;
  return at;
}

void SpillFile::read(void* data, std::uint64_t bytes, std::uint64_t at) const {
  for (std::uint64_t done = 0; done < bytes;) {
    const ssize_t n = ::pread(fd_, static_cast<char*>(data) + done, bytes - done, static_cast<off_t>(at + done));
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      throw std::runtime_error("cannot read a spilled keyframe cloud back");
    }
    done += static_cast<std::uint64_t>(n);
  }
}

}  // namespace barymap::frontend
