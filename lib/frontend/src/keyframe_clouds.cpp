// Front end: keyframe map clouds in memory or in a temporary file (see keyframe_clouds.hpp).
#include <barymap/frontend/keyframe_clouds.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

namespace barymap::frontend {

// An unlinked temporary file: written at its end by one tracker, read at any offset by any
// thread (pread/pwrite keep no shared position).
class KeyframeClouds::File {
 public:
  File() {
    const char* dir = std::getenv("TMPDIR");
    std::string path = std::string(dir && *dir ? dir : "/tmp") + "/barymap_clouds_XXXXXX";
    fd_ = ::mkstemp(path.data());
    if (fd_ < 0) throw std::runtime_error("cannot create a temporary file in " + path.substr(0, path.rfind('/')) +
                                          " for the keyframe clouds (" + std::strerror(errno) +
                                          "): set TMPDIR, or scale.spill_map_clouds=false");
    ::unlink(path.c_str());
  }
  ~File() { ::close(fd_); }
  File(const File&) = delete;
  File& operator=(const File&) = delete;

  std::uint64_t append(const void* data, std::uint64_t bytes) {
    const std::uint64_t at = end_;
    for (std::uint64_t done = 0; done < bytes;) {
      const ssize_t n = ::pwrite(fd_, static_cast<const char*>(data) + done, bytes - done, static_cast<off_t>(at + done));
      if (n <= 0) {
        if (n < 0 && errno == EINTR) continue;
        throw std::runtime_error(std::string("writing a keyframe cloud to the temporary file failed (") +
                                 std::strerror(errno) + "): free space, set TMPDIR, or scale.spill_map_clouds=false");
      }
      done += static_cast<std::uint64_t>(n);
    }
    end_ += bytes;
    return at;
  }
  void read(void* data, std::uint64_t bytes, std::uint64_t at) const {
    for (std::uint64_t done = 0; done < bytes;) {
      const ssize_t n = ::pread(fd_, static_cast<char*>(data) + done, bytes - done, static_cast<off_t>(at + done));
      if (n <= 0) {
        if (n < 0 && errno == EINTR) continue;
        throw std::runtime_error("cannot read a spilled keyframe cloud back");
      }
      done += static_cast<std::uint64_t>(n);
    }
  }

 private:
  int fd_ = -1;
  std::uint64_t end_ = 0;
};

void KeyframeClouds::spill() {
  if (!spill_) spill_ = std::make_shared<File>();
}

void KeyframeClouds::push_back(const Cloud::Ptr& cloud) {
  if (!spill_) {
    entries_.push_back({cloud, nullptr, 0, 0});
    return;
  }
  // The points as they are in memory (PointT is a padded POD): read back bit for bit.
  const std::uint64_t points = cloud->size();
  const std::uint64_t at = spill_->append(cloud->points.data(), points * sizeof(PointT));
  entries_.push_back({nullptr, spill_, at, points});
}

void KeyframeClouds::append(const KeyframeClouds& other, size_t k) { entries_.push_back(other.entries_.at(k)); }

Cloud::Ptr KeyframeClouds::operator[](size_t k) const {
  const Entry& e = entries_.at(k);
  if (e.cloud) return e.cloud;
  Cloud::Ptr cloud(new Cloud);
  cloud->resize(e.points);
  e.file->read(cloud->points.data(), e.points * sizeof(PointT), e.offset);
  return cloud;
}

}  // namespace barymap::frontend
