// Front end: where scans come from: a ScanSource (a folder of PCD, PLY or KITTI .bin files in
// natural order with timestamps; a ROS bag topic or an MRPT rawlog in the optional components).
#pragma once

#include <barymap/io/point_cloud_io.hpp>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <string>
#include <vector>

namespace barymap::frontend {

using PointT = pcl::PointXYZI;
using Cloud = pcl::PointCloud<PointT>;

struct ScanFile {
  std::string path;   // the file (empty for a scan inside a container)
  std::string name;   // file name, or how the container names the scan
  double time = 0.0;  // seconds
};

struct ScanList {
  std::vector<ScanFile> files;  // natural (numeric-aware) order
  std::string time_source;      // "times.txt at ...", "file names" or "none (index * 0.1 s)"
  std::vector<std::pair<std::string, std::string>>
      skipped_entries;  // scan-named entries that are
                        // no readable file (a looping or dangling link), and why
  std::vector<std::string> warnings;
};

// Lists *.pcd, *.ply and *.bin in `dir` (not recursive), sorted naturally (scan2 before scan10).
// Timestamps: a times.txt in the folder or beside it (one per scan), else numeric file names
// (seconds, or nanoseconds when larger than 1e12), else index * 0.1 s. Throws std::runtime_error
// when the folder is missing or holds no scan file. Links that loop or dangle are skipped (and,
// when they have a scan's name, listed in skipped_entries).
ScanList listScans(const std::string& dir);

// A sequence of scans to map. read() is called from one thread at a time (the prefetch thread),
// for each index once, in order; unless randomAccess(): then from several threads at once, in
// any order, an index perhaps twice (chunked mapping).
class ScanSource {
 public:
  virtual ~ScanSource() = default;
  virtual const ScanList& scans() const = 0;
  virtual bool randomAccess() const { return false; }
  // Scan `index` as readScan() gives it: false and `error` for one that cannot be used.
  virtual bool read(size_t index, Cloud& cloud, std::string& error, std::vector<double>* time) const = 0;
  // What the scans come from, for messages: "'DIR'", "topic /points of 'DRIVE.bag'".
  virtual std::string description() const = 0;
};

// The scans of a folder (listScans), read by barymap's checked readers.
class FolderScanSource : public ScanSource {
 public:
  FolderScanSource(const std::string& dir, int bin_fields = 4);
  const ScanList& scans() const override { return list_; }
  bool randomAccess() const override { return true; }
  bool read(size_t index, Cloud& cloud, std::string& error, std::vector<double>* time) const override;
  std::string description() const override { return "'" + dir_ + "'"; }

 private:
  std::string dir_;
  int bin_fields_;
  ScanList list_;
};

// "no scans in SOURCE", with why when entries were skipped (a container cut short, a chunk
// that does not decompress): what a run with nothing to read says.
std::string noScansMessage(const ScanSource& source);

// Decoded points (and raw per-point stamps, any unit, or empty) as a scan: non-finite points
// dropped, stamps as relativeSeconds(). False and `error` when no finite point is left.
bool toScan(const std::vector<io::PointXYZI>& points, const std::vector<double>& raw_time, Cloud& cloud,
            std::string& error, std::vector<double>* time);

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
