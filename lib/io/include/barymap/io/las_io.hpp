// I/O: ASPRS LAS 1.4 point clouds (point data record format 6), written by barymap: what GIS and
// survey tools (QGIS, PDAL, CloudCompare, laspy) open, with the coordinate system they need.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace barymap::io {

struct LasPoint {
  Eigen::Vector3d xyz;  // in the file's coordinate system, metres
  std::uint16_t intensity = 0;
};

struct LasOptions {
  double scale = 0.001;  // metres per integer step (1 mm): offsets at the cloud's minimum
                         // keep that precision over any extent a map has
  std::string wkt;       // the coordinate system (OGC WKT), written as an LASF_Projection VLR
  std::string software = "barymap";
};

// Writes `points` as LAS 1.4, point format 6 (return 1 of 1, no GPS time), atomically. Throws when
// a coordinate is not finite or does not fit the integer range at `scale`.
void writeLas(const std::string& path, const std::vector<LasPoint>& points, const LasOptions& options);

// The same from `count` points handed out in blocks, in order, whose bounds are lo..hi (the header
// holds them, before the points): a cloud larger than memory. Throws, leaving no file, when a
// point is not finite or outside the bounds, or the blocks hold another number of points.
using LasBlock = std::function<void(const LasPoint* points, std::size_t n)>;
void writeLas(const std::string& path, std::uint64_t count, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
              const std::function<void(const LasBlock& block)>& points, const LasOptions& options);

// The OGC WKT of WGS 84 / UTM zone `zone` (north or south), EPSG 326zz / 327zz; heights are
// ellipsoidal.
std::string utmWkt(int zone, bool north);
// A local engineering frame in metres (the map's frame without GNSS).
std::string localWkt(const std::string& name);

}  // namespace barymap::io
