// I/O: GNSS CSV and georeference (GeographicLib).
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/json.hpp>

#include "text_parse.hpp"

#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace barymap::io {

using namespace barymap::backend;

namespace {
std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) {
    const auto a = cell.find_first_not_of(" \t\r"), b = cell.find_last_not_of(" \t\r");
    out.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}
// A whole-token integer (an optional sign and digits), within int64.
bool integer(const std::string& s, std::int64_t& v) {
  if (s.empty()) return false;
  size_t k = s[0] == '-' || s[0] == '+' ? 1 : 0;
  if (k == s.size()) return false;
  for (size_t i = k; i < s.size(); ++i)
    if (!std::isdigit(static_cast<unsigned char>(s[i]))) return false;
  errno = 0;
  v = std::strtoll(s.c_str(), nullptr, 10);
  return errno != ERANGE;
}
bool number(const std::string& s, double& v) {
  if (s.empty()) return false;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return *end == '\0' && std::isfinite(v);
}
}  // namespace

GnssFile readGnssCsv(const std::string& path, const std::string& key_column) {
  std::ifstream in(path);
  if (!in) throw detail::cannotOpen("GNSS", path);
  GnssFile out;
  std::string line;
  int n = 0;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty GNSS file");
  ++n;
  const auto header = splitCsv(line);
  const std::vector<std::string> want = {key_column, "lat", "lon", "alt", "sigma_h", "sigma_v"};
  if (header != want)
    throw std::runtime_error(path + ":1: expected the header '" + key_column + ",lat,lon,alt,sigma_h,sigma_v'");
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto cells = splitCsv(line);
    const std::string where = path + ":" + std::to_string(n) + ": ";
    GeodeticFix f;
    f.line = n;
    if (cells.size() != 6) {
      out.skipped.push_back(where + "expected 6 fields");
      continue;
    }
    if (key_column == "vertex") {
      if (!integer(cells[0], f.vertex)) {
        out.skipped.push_back(where + "vertex id must be an integer");
        continue;
      }
    } else if (!number(cells[0], f.time)) {
      out.skipped.push_back(where + "bad " + key_column);
      continue;
    }
    if (!number(cells[1], f.lat) || !number(cells[2], f.lon) || std::abs(f.lat) > 90 || std::abs(f.lon) > 180) {
      out.skipped.push_back(where + "impossible latitude/longitude");
      continue;
    }
    f.has_altitude = !cells[3].empty();
    if (f.has_altitude && (!number(cells[3], f.alt) || !geodeticProblem(f.lat, f.lon, f.alt).empty())) {
      out.skipped.push_back(where + "bad altitude");
      continue;
    }
    if (!number(cells[4], f.sigma_h) || !number(cells[5], f.sigma_v) || !(f.sigma_h > 0) || !(f.sigma_v > 0)) {
      out.skipped.push_back(where + "sigmas must be positive numbers");
      continue;
    }
    out.fixes.push_back(f);
  }
  return out;
}

Eigen::Vector3d Georeference::toEnu(double lat, double lon, double alt) const {
  const GeographicLib::LocalCartesian lc(lat0, lon0, alt0);
  Eigen::Vector3d p;
  lc.Forward(lat, lon, alt, p.x(), p.y(), p.z());
  return p;
}

void Georeference::toGeodetic(const Eigen::Vector3d& enu, double& lat, double& lon, double& alt) const {
  const GeographicLib::LocalCartesian lc(lat0, lon0, alt0);
  lc.Reverse(enu.x(), enu.y(), enu.z(), lat, lon, alt);
}

void Georeference::toUtm(const Eigen::Vector3d& enu, int& zone, bool& north, double& easting, double& northing,
                         int force_zone) const {
  double lat, lon, alt, gamma, k;
  toGeodetic(enu, lat, lon, alt);
  GeographicLib::UTMUPS::Forward(lat, lon, zone, north, easting, northing, gamma, k,
                                 force_zone > 0 ? force_zone : GeographicLib::UTMUPS::STANDARD);
}

struct UtmProjection::Frame {
  GeographicLib::LocalCartesian local;
};

UtmProjection::UtmProjection(const Georeference& georef)
    : frame_(new Frame{GeographicLib::LocalCartesian(georef.lat0, georef.lon0, georef.alt0)}) {
  double e, n;
  georef.toUtm(Eigen::Vector3d::Zero(), zone_, north_, e, n);
}

UtmProjection::~UtmProjection() = default;

Eigen::Vector3d UtmProjection::operator()(const Eigen::Vector3d& enu) const {
  double lat, lon, alt, easting, northing, gamma, k;
  int zone;
  bool north;
  frame_->local.Reverse(enu.x(), enu.y(), enu.z(), lat, lon, alt);
  GeographicLib::UTMUPS::Forward(lat, lon, zone, north, easting, northing, gamma, k, zone_);
  return {easting, northing, alt};
}

std::string geodeticProblem(double lat, double lon, double alt) {
  if (!(std::abs(lat) <= 90)) return "latitude " + std::to_string(lat) + " is outside [-90, 90] degrees";
  if (!(std::abs(lon) <= 180)) return "longitude " + std::to_string(lon) + " is outside [-180, 180] degrees";
  if (!(std::abs(alt) <= 1e5)) return "altitude " + std::to_string(alt) + " m is beyond 100 km of the ellipsoid";
  return "";
}

Georeference originAt(const GeodeticFix& f) { return {f.lat, f.lon, f.has_altitude ? f.alt : 0.0}; }

GnssFix toEnuFix(const GeodeticFix& f, const Georeference& g) {
  GnssFix fix;
  fix.enu = g.toEnu(f.lat, f.lon, f.has_altitude ? f.alt : g.alt0);
  fix.has_altitude = f.has_altitude;
  fix.sigma_h = f.sigma_h;
  fix.sigma_v = f.sigma_v;
  return fix;
}

void writeGeoreference(const std::string& path, const Georeference& g) {
  int zone;
  bool north;
  double e, n;
  g.toUtm(Eigen::Vector3d::Zero(), zone, north, e, n);
  // The origin exactly as used (it reads back as the same doubles); UTM is derived, to 0.1 mm.
  char utm[160];
  std::snprintf(utm, sizeof utm, "origin_utm:\n  zone: %d\n  hemisphere: %s\n  easting: %.4f\n  northing: %.4f\n", zone,
                north ? "north" : "south", e, n);
  const std::string text =
      "# The outputs' world frame: local ENU (x east, y north, z up, metres) at this WGS-84 origin.\n"
      "frame: ENU\norigin:\n  lat: " +
      roundTripText(g.lat0) + "\n  lon: " + roundTripText(g.lon0) + "\n  alt: " + roundTripText(g.alt0) + "\n" + utm;
  writeFileAtomically(path, [&](std::ostream& os) { os << text; });
}

}  // namespace barymap::io
