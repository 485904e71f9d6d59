// Front end: scan listing and reading (io's checked readers, into PCL clouds).
#include <barymap/frontend/scan_source.hpp>

#include <barymap/io/scan_readers.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace barymap::frontend {

namespace fs = std::filesystem;

bool naturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      std::string na = a.substr(i, i2 - i), nb = b.substr(j, j2 - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = i2, j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i, ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

namespace {
bool readTimes(const fs::path& file, size_t count, std::vector<double>& times, std::vector<std::string>& warnings) {
  std::ifstream in(file);
  if (!in) return false;
  std::vector<double> t;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    char* end = nullptr;
    const double v = std::strtod(line.c_str(), &end);
    if (end == line.c_str() || !std::isfinite(v)) {
      warnings.push_back(file.string() + ":" + std::to_string(n) + ": not a timestamp; times.txt ignored");
      return false;
    }
    t.push_back(v);
  }
  if (t.size() != count) {
    warnings.push_back(file.string() + " has " + std::to_string(t.size()) + " timestamps for " + std::to_string(count) +
                       " scans; ignored");
    return false;
  }
  times = t;
  return true;
}
}  // namespace

ScanList listScans(const std::string& dir_text) {
  // "DIR/" names DIR: its parent holds the times.txt beside it.
  fs::path dir = fs::path(dir_text).lexically_normal();
  if (dir.filename().empty() && dir.has_parent_path()) dir = dir.parent_path();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error("scan folder '" + dir_text + "' does not exist");
  ScanList list;
  fs::directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec);
  if (ec) throw std::runtime_error("cannot list the scan folder '" + dir_text + "': " + ec.message());
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) throw std::runtime_error("cannot list the scan folder '" + dir_text + "': " + ec.message());
    const fs::directory_entry& entry = *it;
    const std::string ext = io::lowerExtension(entry.path().string());
    const bool scan_name = ext == ".pcd" || ext == ".ply" || ext == ".bin";
    // A link that loops or dangles is no scan; one with a scan's name is counted.
    std::error_code status_error;
    const bool regular = entry.is_regular_file(status_error);
    if (status_error || !regular) {
      if (scan_name && (status_error || entry.is_symlink(status_error)))
        list.skipped_entries.push_back(
            {entry.path().filename().string(),
             status_error ? "cannot follow it: " + status_error.message() : "a symbolic link to no regular file"});
      continue;
    }
    if (!scan_name) continue;
    list.files.push_back({entry.path().string(), entry.path().filename().string(), 0.0});
  }
  for (const auto& [name, why] : list.skipped_entries) list.warnings.push_back("skipped " + name + ": " + why);
  if (list.files.empty()) throw std::runtime_error("no scans (*.pcd, *.ply, *.bin) in '" + dir_text + "'");
  std::sort(list.files.begin(), list.files.end(),
            [](const ScanFile& a, const ScanFile& b) { return naturalLess(a.name, b.name); });
  std::vector<double> times;
  for (const fs::path& candidate : {dir / "times.txt", dir.parent_path() / "times.txt"}) {
    if (fs::exists(candidate) && readTimes(candidate, list.files.size(), times, list.warnings)) {
      list.time_source = "times.txt at " + candidate.string();
      break;
    }
  }
  if (times.empty()) {
    bool numeric = true;
    for (const ScanFile& f : list.files) {
      const std::string stem = fs::path(f.name).stem().string();
      char* end = nullptr;
      const double v = std::strtod(stem.c_str(), &end);
      if (end == stem.c_str() || *end != '\0' || !(v > 1e6)) {
        numeric = false;
        break;
      }
      times.push_back(v > 1e12 ? v * 1e-9 : v);
    }
    if (numeric)
      list.time_source = "file names";
    else
      times.clear();
  }
  if (times.empty()) {
    list.time_source = "none (index * 0.1 s)";
    for (size_t k = 0; k < list.files.size(); ++k) times.push_back(0.1 * static_cast<double>(k));
  }
  for (size_t k = 0; k < list.files.size(); ++k) list.files[k].time = times[k];
  return list;
}

bool readScan(const std::string& path, Cloud& cloud, std::string& error, std::vector<double>* time, int bin_fields) {
  cloud.clear();
  if (time) time->clear();
  std::vector<io::PointXYZI> points;
  std::vector<double> raw_time;
  try {
    points = io::readScanFile(path, time ? &raw_time : nullptr, bin_fields);
  } catch (const std::exception& e) {
    // The reader's message starts with the path; the caller names the file itself.
    const std::string what = e.what();
    error = what.rfind(path + ": ", 0) == 0 ? what.substr(path.size() + 2) : what;
    return false;
  }
  return toScan(points, raw_time, cloud, error, time);
}

std::string noScansMessage(const ScanSource& source) {
  const auto& skipped = source.scans().skipped_entries;
  std::string out = "no scans in " + source.description();
  if (!skipped.empty())
    out += ": " + skipped.front().second +
           (skipped.size() > 1 ? " (and " + std::to_string(skipped.size() - 1) + " more skipped)" : "");
  return out;
}

bool toScan(const std::vector<io::PointXYZI>& points, const std::vector<double>& raw_time, Cloud& cloud,
            std::string& error, std::vector<double>* time) {
  cloud.clear();
  if (time) time->clear();
  cloud.reserve(points.size());
  const bool timed = time && raw_time.size() == points.size();
  std::vector<double> kept_time;
  for (size_t k = 0; k < points.size(); ++k) {
    const io::PointXYZI& p = points[k];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    PointT q;
    q.x = p.x, q.y = p.y, q.z = p.z, q.intensity = p.intensity;
    cloud.push_back(q);
    if (timed) kept_time.push_back(raw_time[k]);
  }
  if (cloud.empty()) {
    error = "no finite points";
    return false;
  }
  if (timed && !kept_time.empty()) *time = relativeSeconds(kept_time);
  return true;
}

FolderScanSource::FolderScanSource(const std::string& dir, int bin_fields)
    : dir_(dir), bin_fields_(bin_fields), list_(listScans(dir)) {}

bool FolderScanSource::read(size_t index, Cloud& cloud, std::string& error, std::vector<double>* time) const {
  return readScan(list_.files.at(index).path, cloud, error, time, bin_fields_);
}

std::vector<double> relativeSeconds(const std::vector<double>& stamps) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double t : stamps)
    if (std::isfinite(t)) lo = std::min(lo, t), hi = std::max(hi, t);
  if (!(hi > lo)) return {};  // no spread (or no finite value): nothing to deskew with
  // A sweep lasts well under a second: the unit is the largest of s, us, ns that makes it so.
  const double span = hi - lo, unit = span <= 1.0 ? 1.0 : span <= 1e6 ? 1e-6 : 1e-9;
  if (span * unit > 1.0) return {};
  std::vector<double> out;
  out.reserve(stamps.size());
  for (double t : stamps) out.push_back(std::isfinite(t) ? (t - lo) * unit : 0.0);
  return out;
}

}  // namespace barymap::frontend
