// I/O: checked readers for scan files: PCD (ascii, binary, binary_compressed), PLY (ascii,
// binary little and big endian) and KITTI .bin (float32 x y z intensity). PCL-free.
//
// PCL 1.13's readers trust their headers (a huge count or size crashes or exhausts memory), so
// barymap reads scans itself: every count and size product is checked for overflow and against
// the file's length before anything is allocated, and the whole file is parsed within its bounds.
// A malformed file is a std::runtime_error saying what is wrong; nothing else escapes.
#pragma once

#include <barymap/io/point_cloud_io.hpp>

#include <string>
#include <vector>

namespace barymap::io {

// x y z of every point, and intensity when the file has a field of that name (else 0).
// Points with non-finite coordinates are kept: the caller decides. With `time`, the per-point
// time is returned there as stored (its unit is the caller's to judge) when the file has one of
// the fields kTimeFields (the first in that order), else `time` is left empty.
inline constexpr const char* kTimeFields[] = {"t", "time", "timestamp", "offset_time"};
std::vector<PointXYZI> readPcd(const std::string& path, std::vector<double>* time = nullptr);
std::vector<PointXYZI> readPly(const std::string& path, std::vector<double>* time = nullptr);
// A .bin scan is float32 records of `fields` values: 4 (KITTI: x y z intensity) or 5 (nuScenes:
// x y z intensity ring; the ring is not used).
std::vector<PointXYZI> readKittiBin(const std::string& path, std::vector<double>* time = nullptr, int fields = 4);
// The layout the bytes of a .bin scan look like: 5 when the size fits 5 floats per point and every
// fifth value is a small whole number (a ring index), else 4 when it fits 4, else 0.
int likelyBinFields(const std::string& bytes);

// The same from bytes already in memory (`name` only for messages): what the fuzz targets call.
std::vector<PointXYZI> parsePcd(const std::string& bytes, const std::string& name, std::vector<double>* time = nullptr);
std::vector<PointXYZI> parsePly(const std::string& bytes, const std::string& name, std::vector<double>* time = nullptr);
std::vector<PointXYZI> parseKittiBin(const std::string& bytes, const std::string& name,
                                     std::vector<double>* time = nullptr, int fields = 4);

// By extension (.pcd, .ply, .bin, any case); another extension is an error.
// The extension of `path`, lower-case, with its dot ("" without one): what says a file's format.
std::string lowerExtension(const std::string& path);

std::vector<PointXYZI> readScanFile(const std::string& path, std::vector<double>* time = nullptr, int bin_fields = 4);
// A scan file's bytes (an error naming it when it cannot be read).
std::string readScanBytes(const std::string& path);

}  // namespace barymap::io
