// Front end: scan listing and reading (PCL's PCD/PLY readers, KITTI .bin by hand).
#include <barymap/frontend/scan_source.hpp>

#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <cstdint>
#include <fstream>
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
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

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
    warnings.push_back(file.string() + " has " + std::to_string(t.size()) + " timestamps for " +
                       std::to_string(count) + " scans; ignored");
    return false;
  }
  times = t;
  return true;
}
}  // namespace

ScanList listScans(const std::string& dir) {
  if (!fs::is_directory(dir)) throw std::runtime_error("scan folder '" + dir + "' does not exist");
  ScanList list;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string ext = lower(entry.path().extension().string());
    if (ext != ".pcd" && ext != ".ply" && ext != ".bin") continue;
    list.files.push_back({entry.path().string(), entry.path().filename().string(), 0.0});
  }
  if (list.files.empty()) throw std::runtime_error("no scans (*.pcd, *.ply, *.bin) in '" + dir + "'");
  std::sort(list.files.begin(), list.files.end(),
            [](const ScanFile& a, const ScanFile& b) { return naturalLess(a.name, b.name); });
  std::vector<double> times;
  for (const fs::path& candidate : {fs::path(dir) / "times.txt", fs::path(dir).parent_path() / "times.txt"}) {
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
      if (end == stem.c_str() || *end != '\0' || !(v > 1e6)) { numeric = false; break; }
      times.push_back(v > 1e12 ? v * 1e-9 : v);
    }
    if (numeric) list.time_source = "file names";
    else times.clear();
  }
  if (times.empty()) {
    list.time_source = "none (index * 0.1 s)";
    for (size_t k = 0; k < list.files.size(); ++k) times.push_back(0.1 * static_cast<double>(k));
  }
  for (size_t k = 0; k < list.files.size(); ++k) list.files[k].time = times[k];
  return list;
}

namespace {
// PCL 1.13's readers crash on some malformed files (a PCD without a header segfaults in
// PCDReader::read), so the header is checked here first, and the payload must fit the file.
bool checkPcdHeader(const std::string& path, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) { error = "cannot open"; return false; }
  in.seekg(0, std::ios::end);
  const auto file_size = static_cast<long long>(in.tellg());
  in.seekg(0);
  std::vector<std::string> fields;
  std::vector<long long> sizes, counts;
  long long width = -1, height = -1, points = -1;
  std::string data, line;
  for (int n = 0; n < 32 && data.empty() && std::getline(in, line); ++n) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key.empty() || key[0] == '#') continue;
    std::string v;
    if (key == "FIELDS") while (ls >> v) fields.push_back(v);
    else if (key == "SIZE") { long long x; while (ls >> x) sizes.push_back(x); }
    else if (key == "COUNT") { long long x; while (ls >> x) counts.push_back(x); }
    else if (key == "WIDTH") ls >> width;
    else if (key == "HEIGHT") ls >> height;
    else if (key == "POINTS") ls >> points;
    else if (key == "DATA") ls >> data;
    else if (key != "VERSION" && key != "TYPE" && key != "VIEWPOINT") { error = "not a PCD header (line '" + line.substr(0, 40) + "')"; return false; }
  }
  if (data.empty()) { error = "no PCD header (DATA line missing)"; return false; }
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (fields.empty() || sizes.size() != fields.size() || counts.size() != fields.size()) {
    error = "PCD header: FIELDS, SIZE and COUNT disagree";
    return false;
  }
  if (std::find(fields.begin(), fields.end(), "x") == fields.end() || std::find(fields.begin(), fields.end(), "y") == fields.end() ||
      std::find(fields.begin(), fields.end(), "z") == fields.end()) {
    error = "PCD has no x y z fields";
    return false;
  }
  if (points < 0) points = width * height;
  if (width < 0 || height < 0 || points < 0 || points != width * height) { error = "PCD header: WIDTH * HEIGHT != POINTS"; return false; }
  long long point_size = 0;
  for (size_t k = 0; k < sizes.size(); ++k) {
    if (sizes[k] <= 0 || counts[k] <= 0) { error = "PCD header: bad SIZE or COUNT"; return false; }
    point_size += sizes[k] * counts[k];
  }
  const long long header = static_cast<long long>(in.tellg());
  if (data == "binary") {
    if (header < 0 || file_size - header < points * point_size) {
      error = "truncated: " + std::to_string(points) + " points need " + std::to_string(points * point_size) +
              " bytes of data, the file has " + std::to_string(file_size - header);
      return false;
    }
  } else if (data == "binary_compressed") {
    std::uint32_t sizes_packed[2] = {0, 0};
    in.read(reinterpret_cast<char*>(sizes_packed), 8);
    if (!in || sizes_packed[1] != static_cast<std::uint64_t>(points * point_size) ||
        static_cast<long long>(sizes_packed[0]) > file_size - header - 8) {
      error = "truncated or inconsistent binary_compressed data";
      return false;
    }
  } else if (data != "ascii") {
    error = "PCD DATA '" + data + "' is not ascii, binary or binary_compressed";
    return false;
  }
  return true;
}

bool checkPlyHeader(const std::string& path, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) { error = "not a PLY file"; return false; }
  bool vertex = false, end = false;
  for (int n = 0; n < 200 && std::getline(in, line); ++n) {
    if (line.rfind("element vertex", 0) == 0) vertex = true;
    if (line.rfind("end_header", 0) == 0) { end = true; break; }
  }
  if (!vertex || !end) { error = "PLY header without 'element vertex' or 'end_header'"; return false; }
  return true;
}
}  // namespace

bool readScan(const std::string& path, Cloud& cloud, std::string& error) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  cloud.clear();
  const std::string ext = lower(fs::path(path).extension().string());
  Cloud raw;
  try {
    if (ext == ".bin") {
      std::ifstream in(path, std::ios::binary);
      if (!in) { error = "cannot open"; return false; }
      in.seekg(0, std::ios::end);
      const auto bytes = static_cast<size_t>(in.tellg());
      if (bytes % 16 != 0) { error = "size " + std::to_string(bytes) + " is not a multiple of 16 (x y z intensity float32)"; return false; }
      in.seekg(0);
      std::vector<float> v(bytes / 4);
      in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(bytes));
      raw.resize(bytes / 16);
      for (size_t k = 0; k < raw.size(); ++k) {
        raw[k].x = v[4 * k], raw[k].y = v[4 * k + 1], raw[k].z = v[4 * k + 2], raw[k].intensity = v[4 * k + 3];
      }
    } else if (ext == ".pcd") {
      if (!checkPcdHeader(path, error)) return false;
      pcl::PCDReader reader;
      if (reader.read(path, raw) < 0) { error = "not a readable PCD file"; return false; }
    } else if (ext == ".ply") {
      if (!checkPlyHeader(path, error)) return false;
      pcl::PLYReader reader;
      if (reader.read(path, raw) < 0) { error = "not a readable PLY file"; return false; }
    } else {
      error = "unknown extension";
      return false;
    }
  } catch (const std::exception& e) {
    error = std::string("corrupt: ") + e.what();
    return false;
  }
  cloud.reserve(raw.size());
  for (const PointT& p : raw)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) cloud.push_back(p);
  if (cloud.empty()) { error = "no finite points"; return false; }
  return true;
}

}  // namespace barymap::frontend
