// I/O: LAS 1.4 writer (ASPRS LAS specification 1.4 R15: public header block, VLRs, PDRF 6).
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/las_io.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <stdexcept>

namespace barymap::io {

namespace {

template <class T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // LAS is little endian, as every machine this builds on
  s.append(b, sizeof(T));
}

void putText(std::string& s, const std::string& text, size_t width) {
  std::string field = text.substr(0, width);
  field.resize(width, '\0');
  s += field;
}

constexpr std::uint16_t kHeaderSize = 375;
constexpr std::uint16_t kRecordLength = 30;  // PDRF 6
constexpr std::uint16_t kVlrHeaderSize = 54;

}  // namespace

void writeLas(const std::string& path, const std::vector<LasPoint>& points, const LasOptions& options) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const LasPoint& p : points) {
    if (!p.xyz.allFinite()) throw std::invalid_argument("LAS: '" + path + "': a point is not finite");
    lo = lo.cwiseMin(p.xyz), hi = hi.cwiseMax(p.xyz);
  }
  if (points.empty()) lo = hi = Eigen::Vector3d::Zero();
  writeLas(
      path, points.size(), lo, hi, [&](const LasBlock& block) { block(points.data(), points.size()); }, options);
}

void writeLas(const std::string& path, std::uint64_t count, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
              const std::function<void(const LasBlock& block)>& points, const LasOptions& options) {
  if (!(options.scale > 0) || !std::isfinite(options.scale))
    throw std::invalid_argument("LAS: scale must be positive, got " + std::to_string(options.scale));
  if (!lo.allFinite() || !hi.allFinite() || (lo.array() > hi.array()).any())
    throw std::invalid_argument("LAS: '" + path + "': the bounds are not finite or not ordered");
  // Offsets on whole metres at the minimum: integers from 0 up, the same precision everywhere.
  const Eigen::Vector3d offset = lo.array().floor();
  const double max_steps = (hi - offset).maxCoeff() / options.scale;
  if (!(max_steps < 2147483647.0))
    throw std::invalid_argument("LAS: '" + path + "': the cloud spans more than 2^31 steps of " +
                                std::to_string(options.scale) + " m");

  std::string vlr;
  if (!options.wkt.empty()) {
    const std::string wkt = options.wkt + '\0';
    put<std::uint16_t>(vlr, 0);           // reserved
    putText(vlr, "LASF_Projection", 16);  // user ID
    put<std::uint16_t>(vlr, 2112);        // record ID: OGC coordinate system WKT
    put<std::uint16_t>(vlr, static_cast<std::uint16_t>(wkt.size()));
    putText(vlr, "OGC coordinate system WKT", 32);
    vlr += wkt;
  }

  std::string h;
  h += "LASF";
  put<std::uint16_t>(h, 0);        // file source ID
  put<std::uint16_t>(h, 1u << 4);  // global encoding: the CRS is WKT (required for PDRF 6)
  h.append(16, '\0');              // project GUID
  put<std::uint8_t>(h, 1);
  put<std::uint8_t>(h, 4);  // version 1.4
  putText(h, "OTHER", 32);  // system identifier: not a sensor of its own
  putText(h, options.software, 32);
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  put<std::uint16_t>(h, static_cast<std::uint16_t>(utc.tm_yday + 1));
  put<std::uint16_t>(h, static_cast<std::uint16_t>(utc.tm_year + 1900));
  put<std::uint16_t>(h, kHeaderSize);
  put<std::uint32_t>(h, static_cast<std::uint32_t>(kHeaderSize + vlr.size()));  // offset to points
  put<std::uint32_t>(h, options.wkt.empty() ? 0 : 1);                           // number of VLRs
  put<std::uint8_t>(h, 6);                                                      // point data record format
  put<std::uint16_t>(h, kRecordLength);
  // Legacy counts (LAS 1.0-1.3 readers) only where they fit and the format allows: not for PDRF 6.
  put<std::uint32_t>(h, 0);
  for (int k = 0; k < 5; ++k) put<std::uint32_t>(h, 0);
  for (int k = 0; k < 3; ++k) put<double>(h, options.scale);
  for (int k = 0; k < 3; ++k) put<double>(h, offset[k]);
  for (int k = 0; k < 3; ++k) put<double>(h, hi[k]), put<double>(h, lo[k]);  // max x, min x, ...
  put<std::uint64_t>(h, 0);                                                  // start of waveform data
  put<std::uint64_t>(h, 0);                                                  // start of first EVLR
  put<std::uint32_t>(h, 0);                                                  // number of EVLRs
  put<std::uint64_t>(h, count);
  put<std::uint64_t>(h, count);  // all are first returns
  for (int k = 1; k < 15; ++k) put<std::uint64_t>(h, 0);
  if (h.size() != kHeaderSize) throw std::logic_error("LAS header size " + std::to_string(h.size()));
  if (!vlr.empty() && vlr.size() < kVlrHeaderSize) throw std::logic_error("LAS VLR size");

  writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os.write(h.data(), static_cast<std::streamsize>(h.size()));
        os.write(vlr.data(), static_cast<std::streamsize>(vlr.size()));
        std::string block;
        block.reserve(kRecordLength * 4096);
        std::uint64_t written = 0;
        points([&](const LasPoint* p, std::size_t n) {
          written += n;
          if (written > count) return;
          for (const LasPoint* end = p + n; p != end; ++p) {
            if (!p->xyz.allFinite()) throw std::invalid_argument("LAS: '" + path + "': a point is not finite");
            if ((p->xyz.array() < lo.array()).any() || (p->xyz.array() > hi.array()).any())
              throw std::invalid_argument("LAS: '" + path + "': a point lies outside the bounds of the header");
            for (int a = 0; a < 3; ++a)
              put<std::int32_t>(block,
                                static_cast<std::int32_t>(std::llround((p->xyz[a] - offset[a]) / options.scale)));
            put<std::uint16_t>(block, p->intensity);
            put<std::uint8_t>(block, 0x11);  // return 1 of 1
            put<std::uint8_t>(block, 0);     // classification flags, channel, scan direction, edge
            put<std::uint8_t>(block, 0);     // classification: never classified
            put<std::uint8_t>(block, 0);     // user data
            put<std::int16_t>(block, 0);     // scan angle
            put<std::uint16_t>(block, 0);    // point source ID
            put<double>(block, 0.0);         // GPS time: not kept through the voxel grid
            if (block.size() >= kRecordLength * 4096) {
              os.write(block.data(), static_cast<std::streamsize>(block.size()));
              block.clear();
            }
          }
        });
        os.write(block.data(), static_cast<std::streamsize>(block.size()));
        if (written != count)
          throw std::runtime_error("LAS: '" + path + "': " + std::to_string(written) + " points handed out, " +
                                   std::to_string(count) + " announced");
      },
      true);
}

std::string utmWkt(int zone, bool north) {
  if (zone < 1 || zone > 60) throw std::invalid_argument("UTM zone " + std::to_string(zone) + " is not 1-60");
  const std::string z = std::to_string(zone);
  const std::string epsg = std::to_string((north ? 32600 : 32700) + zone);
  return "PROJCS[\"WGS 84 / UTM zone " + z + (north ? "N" : "S") +
         "\",GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\",SPHEROID[\"WGS "
         "84\",6378137,298.257223563,AUTHORITY[\"EPSG\",\"7030\"]],"
         "AUTHORITY[\"EPSG\",\"6326\"]],PRIMEM[\"Greenwich\",0,AUTHORITY[\"EPSG\",\"8901\"]],UNIT[\"degree\","
         "0.0174532925199433,AUTHORITY[\"EPSG\",\"9122\"]],AUTHORITY[\"EPSG\",\"4326\"]],PROJECTION[\"Transverse_"
         "Mercator\"],"
         "PARAMETER[\"latitude_of_origin\",0],PARAMETER[\"central_meridian\"," +
         std::to_string(6 * zone - 183) +
         "],PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\",500000],PARAMETER[\"false_northing\"," +
         (north ? "0" : "10000000") +
         "],UNIT[\"metre\",1,AUTHORITY[\"EPSG\",\"9001\"]],AXIS[\"Easting\",EAST],AXIS[\"Northing\",NORTH],"
         "AUTHORITY[\"EPSG\",\"" +
         epsg + "\"]]";
}

std::string localWkt(const std::string& name) {
  return "LOCAL_CS[\"" + name + "\",LOCAL_DATUM[\"" + name +
         "\",0],UNIT[\"metre\",1],AXIS[\"X\",OTHER],AXIS[\"Y\",OTHER],"
         "AXIS[\"Z\",UP]]";
}

}  // namespace barymap::io
