// I/O: one complete set of outputs per run (see output_folder.hpp).
#include <barymap/io/output_folder.hpp>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <regex>
#include <stdexcept>
#include <system_error>

namespace barymap::io {

namespace fs = std::filesystem;

OutputFolder::OutputFolder(const std::string& dir, std::vector<std::string> owned)
    : dir_(dir), owned_(std::move(owned)) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create the output folder '" + dir + "': " + ec.message());
  const std::string lock = (fs::path(dir) / ".barymap.lock").string();
  lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) throw std::runtime_error("cannot create '" + lock + "': " + std::strerror(errno));
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    throw std::runtime_error("another barymap run is writing to '" + dir + "' (it holds " + lock + ")");
  }
  // Holding the lock, nothing else writes here: what temporary files and staging folders there
  // are were left by killed runs.
  static const std::regex leftover(R"(.*\.tmp\.[0-9]+|\.staging\.[0-9]+)");
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (std::regex_match(e.path().filename().string(), leftover)) fs::remove_all(e.path(), ec);
  }
  staging_ = (fs::path(dir) / (".staging." + std::to_string(::getpid()))).string();
  fs::create_directory(staging_, ec);
  if (ec) throw std::runtime_error("cannot create '" + staging_ + "': " + ec.message());
}

OutputFolder::~OutputFolder() {
  std::error_code ec;
  fs::remove_all(staging_, ec);
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the lock
}

std::string OutputFolder::staged(const std::string& name) const { return (fs::path(staging_) / name).string(); }

void OutputFolder::commit(const std::string& last) {
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(staging_)) files.push_back(e.path());
  std::stable_partition(files.begin(), files.end(), [&](const fs::path& p) { return p.filename() != last; });
  // Renames within one file system take no space, so once everything is staged they succeed.
  for (const fs::path& f : files) fs::rename(f, fs::path(dir_) / f.filename());
  std::error_code ec;
  for (const std::string& name : owned_)
    if (std::none_of(files.begin(), files.end(), [&](const fs::path& p) { return p.filename() == name; }))
      fs::remove(fs::path(dir_) / name, ec);
}

}  // namespace barymap::io
