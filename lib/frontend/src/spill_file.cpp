// Front end: the temporary file keyframe clouds and map tiles are spilled to (see spill_file.hpp).
#include "spill_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <utility>
#include <vector>

namespace barymap::frontend {

SpillFile::SpillFile(std::string contents, std::string setting)
    : contents_(std::move(contents)), setting_(std::move(setting)) {
  const char* dir = std::getenv("TMPDIR");
  std::string path = std::string(dir && *dir ? dir : "/tmp") + "/barymap_clouds_XXXXXX";
  fd_ = ::mkstemp(path.data());
  if (fd_ < 0)
    throw std::runtime_error("cannot create a temporary file in " + path.substr(0, path.rfind('/')) + " for the " +
                             contents_ + " (" + std::strerror(errno) + "): set TMPDIR, or " + setting_);
  ::unlink(path.c_str());
}

std::shared_ptr<SpillFile> SpillFile::existing(const std::string& path) {
  std::shared_ptr<SpillFile> f(new SpillFile());
  f->path_ = path;
  f->fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (f->fd_ < 0) throw std::runtime_error("cannot open " + path + " (" + std::strerror(errno) + ")");
  return f;
}

SpillFile::~SpillFile() { ::close(fd_); }

std::uint64_t SpillFile::append(const void* data, std::uint64_t bytes) {
  if (!path_.empty()) throw std::logic_error("appending to " + path_ + ", which is read in place");
  const std::uint64_t at = end_;
  for (std::uint64_t done = 0; done < bytes;) {
    const ssize_t n = ::pwrite(fd_, static_cast<const char*>(data) + done, bytes - done, static_cast<off_t>(at + done));
    if (n <= 0) {
      if (n < 0 && errno == EINTR) continue;
      throw std::runtime_error("writing the " + contents_ + " to the temporary file failed (" + std::strerror(errno) +
                               "): free space, set TMPDIR, or " + setting_);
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
      throw std::runtime_error(path_.empty()
                                   ? "cannot read the " + contents_ + " back from the temporary file"
                                   : "cannot read a keyframe cloud from " + path_ + " (changed since the start?)");
    }
    done += static_cast<std::uint64_t>(n);
  }
}

std::uint64_t SpillFile::appendPoints(const Cloud& cloud) {
  std::vector<float> packed;
  packed.reserve(4 * cloud.size());
  for (const PointT& p : cloud.points) packed.insert(packed.end(), {p.x, p.y, p.z, p.intensity});
  return append(packed.data(), packed.size() * sizeof(float));
}

void SpillFile::readPoints(Cloud& cloud, std::uint64_t points, std::uint64_t at) const {
  // Into the front half of the cloud's own buffer, then spread out from the last point back, so
  // that no point is overwritten before it is read.
  static_assert(sizeof(PointT) >= kPackedPointBytes, "a packed point is no larger than PointT");
  cloud.resize(points);
  auto* packed = reinterpret_cast<float*>(cloud.points.data());
  read(packed, points * kPackedPointBytes, at);
  for (std::uint64_t i = points; i-- > 0;) {
    const float x = packed[4 * i], y = packed[4 * i + 1], z = packed[4 * i + 2], intensity = packed[4 * i + 3];
    cloud.points[i] = PointT(x, y, z, intensity);
  }
}

}  // namespace barymap::frontend
