// Front end: the scans of a folder (PCD, PLY, KITTI .bin), in natural order, with timestamps.
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <string>
#include <vector>

namespace barymap::frontend {

using PointT = pcl::PointXYZI;
using Cloud = pcl::PointCloud<PointT>;

struct ScanFile {
  std::string path;
  std::string name;    // file name
  double time = 0.0;   // seconds
};

struct ScanList {
  std::vector<ScanFile> files;       // natural (numeric-aware) order
  std::string time_source;           // "times.txt at ...", "file names" or "none (index * 0.1 s)"
  std::vector<std::pair<std::string, std::string>> skipped_entries;  // scan-named entries that are
                                     // no readable file (a looping or dangling link), and why
  std::vector<std::string> warnings;
};

// Lists *.pcd, *.ply and *.bin in `dir` (not recursive), sorted naturally (scan2 before scan10).
// Timestamps: a times.txt in the folder or beside it (one per scan), else numeric file names
// (seconds, or nanoseconds when larger than 1e12), else index * 0.1 s. Throws std::runtime_error
// when the folder is missing or holds no scan file. Links that loop or dangle are skipped (and,
// when they have a scan's name, listed in skipped_entries).
ScanList listScans(const std::string& dir);

// Natural order of two names: digit runs compare as numbers.
bool naturalLess(const std::string& a, const std::string& b);

// Reads one scan (x y z, and intensity when present; 0 otherwise). Non-finite points are dropped.
// Returns false and sets `error` for an unreadable or corrupt file, or one with no points.
// With `time`, the per-point time of the kept points in seconds after the earliest (empty when
// the file has none; see relativeSeconds). `bin_fields`: floats per point of a .bin scan (4 or 5).
bool readScan(const std::string& path, Cloud& cloud, std::string& error, std::vector<double>* time = nullptr,
              int bin_fields = 4);
// Per-point stamps as seconds after the earliest, the unit (s, us or ns) judged from their spread:
// the largest that makes a sweep last at most a second. Empty when they do not spread or cannot.
std::vector<double> relativeSeconds(const std::vector<double>& stamps);

}  // namespace barymap::frontend
