// I/O: GNSS fixes (CSV) and the georeference (WGS-84 origin of the local ENU frame, UTM).
#pragma once

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/pose_graph.hpp>

#include <memory>
#include <string>
#include <vector>

namespace barymap::io {

struct GeodeticFix {
  std::int64_t vertex = -1;  // `optimize` files
  double time = 0.0;         // `map` files
  double lat = 0, lon = 0, alt = 0;
  bool has_altitude = true;
  double sigma_h = 1, sigma_v = 1;
  int line = 0;
};

struct GnssFile {
  std::vector<GeodeticFix> fixes;
  std::vector<std::string> skipped;  // "file:line: why" for every unusable line
};

// Reads `vertex,lat,lon,alt,sigma_h,sigma_v` (key_column "vertex") or `time,...` ("time"), with
// a header line; alt may be empty. Bad lines (impossible coordinates, non-positive sigmas, NaN,
// missing fields) are skipped and listed. Throws std::runtime_error when the file cannot be read or
// the header is wrong.
GnssFile readGnssCsv(const std::string& path, const std::string& key_column);

// The local ENU frame at a WGS-84 origin (GeographicLib::LocalCartesian), and UTM.
struct Georeference {
  double lat0 = 0, lon0 = 0, alt0 = 0;
  Eigen::Vector3d toEnu(double lat, double lon, double alt) const;
  void toGeodetic(const Eigen::Vector3d& enu, double& lat, double& lon, double& alt) const;
  // UTM zone, hemisphere, easting, northing of an ENU point: in its own zone, or in `force_zone`
  // (1-60) when given, so that a map across a zone boundary stays in one coordinate system.
  void toUtm(const Eigen::Vector3d& enu, int& zone, bool& north, double& easting, double& northing,
             int force_zone = 0) const;
};

// Many ENU points (a map) to UTM in one zone, the origin's: the same numbers as toUtm() with
// that zone and toGeodetic()'s height, from one local frame for all of them.
class UtmProjection {
 public:
  explicit UtmProjection(const Georeference& georef);
  ~UtmProjection();
  UtmProjection(const UtmProjection&) = delete;
  UtmProjection& operator=(const UtmProjection&) = delete;
  int zone() const { return zone_; }
  bool north() const { return north_; }  // the origin's hemisphere
  // Easting, northing and ellipsoidal height of `enu`.
  Eigen::Vector3d operator()(const Eigen::Vector3d& enu) const;

 private:
  struct Frame;
  std::unique_ptr<const Frame> frame_;
  int zone_ = 0;
  bool north_ = true;
};

// What is wrong with a geodetic position (latitude outside [-90, 90] degrees, longitude outside
// [-180, 180], altitude beyond 100 km of the ellipsoid, or non-finite), or "" when nothing is.
std::string geodeticProblem(double lat, double lon, double alt);

// The ENU origin at a fix (altitude 0 when the fix has none).
Georeference originAt(const GeodeticFix& fix);
// A fix in the ENU frame of `georef`, sigmas copied (node left 0 for the caller). A lat/lon-only
// fix takes the origin's altitude; its z row is not used.
backend::GnssFix toEnuFix(const GeodeticFix& fix, const Georeference& georef);

// Writes georef.yaml: the origin, the frame ("ENU at origin, metres"), and its UTM position.
void writeGeoreference(const std::string& path, const Georeference& georef);

}  // namespace barymap::io
