// I/O: WGS-84 <-> ENU against an independent implementation and GeographicLib's documented example,
// and the GNSS CSV reader's handling of bad lines.
#include <barymap/io/gnss_io.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../support/scratch.hpp"

namespace barymap::io {
namespace {

// Independent: geodetic -> ECEF (WGS-84) -> ENU at the origin, by the textbook formulas.
Eigen::Vector3d ecef(double lat_deg, double lon_deg, double h) {
  const double a = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f);
  const double lat = lat_deg * M_PI / 180, lon = lon_deg * M_PI / 180;
  const double N = a / std::sqrt(1 - e2 * std::sin(lat) * std::sin(lat));
  return {(N + h) * std::cos(lat) * std::cos(lon), (N + h) * std::cos(lat) * std::sin(lon),
          (N * (1 - e2) + h) * std::sin(lat)};
}
Eigen::Vector3d enuByHand(double lat0, double lon0, double h0, double lat, double lon, double h) {
  const double phi = lat0 * M_PI / 180, lam = lon0 * M_PI / 180;
  Eigen::Matrix3d R;
  R << -std::sin(lam), std::cos(lam), 0, -std::sin(phi) * std::cos(lam), -std::sin(phi) * std::sin(lam), std::cos(phi),
      std::cos(phi) * std::cos(lam), std::cos(phi) * std::sin(lam), std::sin(phi);
  return R * (ecef(lat, lon, h) - ecef(lat0, lon0, h0));
}

TEST(Geodesy, EnuMatchesAnIndependentImplementationAndRoundTrips) {
  Georeference g{22.3364, 114.2655, 20.0};
  for (double dlat : {-0.05, 0.0, 0.013, 0.2})
    for (double dlon : {-0.1, 0.0, 0.07})
      for (double h : {-30.0, 20.0, 450.0}) {
        const Eigen::Vector3d enu = g.toEnu(g.lat0 + dlat, g.lon0 + dlon, h);
        EXPECT_LT((enu - enuByHand(g.lat0, g.lon0, g.alt0, g.lat0 + dlat, g.lon0 + dlon, h)).norm(), 1e-3);
        double lat, lon, alt;
        g.toGeodetic(enu, lat, lon, alt);
        EXPECT_NEAR(lat, g.lat0 + dlat, 1e-10);
        EXPECT_NEAR(lon, g.lon0 + dlon, 1e-10);
        EXPECT_NEAR(alt, h, 1e-6);
      }
  // GeographicLib's LocalCartesian example: origin Paris, point Calais.
  Georeference paris{48 + 50 / 60.0, 2 + 20 / 60.0, 0.0};
  const Eigen::Vector3d calais = paris.toEnu(50.9, 1.8, 0.0);
  EXPECT_NEAR(calais.x(), -37518.6, 0.1);
  EXPECT_NEAR(calais.y(), 229949.0, 1.0);
  EXPECT_NEAR(calais.z(), -4260.43, 0.1);
  int zone;
  bool north;
  double e, n;
  g.toUtm(Eigen::Vector3d::Zero(), zone, north, e, n);
  EXPECT_EQ(zone, 50);  // 114.27 E lies in 114-120 E
  EXPECT_TRUE(north);
}

// A map's points in UTM: the same numbers as toUtm() in the origin's zone and toGeodetic()'s
// height, also for a point across the zone boundary; on the central meridian the easting is the
// false easting, 500 km; south of the equator the hemisphere is the origin's.
TEST(Geodesy, UtmProjectionIsToUtmInTheOriginsZone) {
  const Georeference edge{22.3, 113.99, 15.0};  // zone 49 ends at 114 E
  const UtmProjection utm(edge);
  EXPECT_EQ(utm.zone(), 49);
  EXPECT_TRUE(utm.north());
  for (const Eigen::Vector3d enu : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-350.5, 12.25, 3.0),
                                    Eigen::Vector3d(20000.0, -4000.0, -12.0)}) {  // the last in zone 50
    int zone;
    bool north;
    double e, n, lat, lon, alt;
    edge.toUtm(enu, zone, north, e, n, 49);
    edge.toGeodetic(enu, lat, lon, alt);
    const Eigen::Vector3d p = utm(enu);
    EXPECT_EQ(p.x(), e);
    EXPECT_EQ(p.y(), n);
    EXPECT_EQ(p.z(), alt);
  }
  // 20 km east in zone 49's grid (scale 1.0014 at 3 degrees from its meridian), not zone 50's.
  const double east = utm(Eigen::Vector3d(20000.0, 0, 0)).x() - utm(Eigen::Vector3d::Zero()).x();
  EXPECT_GT(east, 20000.0);
  EXPECT_LT(east, 20060.0);
  const UtmProjection meridian(Georeference{-33.9, 117.0, 0.0});
  EXPECT_EQ(meridian.zone(), 50);
  EXPECT_FALSE(meridian.north());
  EXPECT_NEAR(meridian(Eigen::Vector3d::Zero()).x(), 500000.0, 1e-6);
  EXPECT_NEAR(meridian(Eigen::Vector3d::Zero()).z(), 0.0, 1e-6);
}

TEST(GnssCsv, BadLinesAreSkippedWithTheirLineNumbers) {
  const auto dir = barymap::test::scratchDir() / "barymap_gnss_csv";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "f.csv") << "vertex,lat,lon,alt,sigma_h,sigma_v\n"
                                  "0,22.3,114.2,20,1.5,3\n"
                                  "1,95.0,114.2,20,1.5,3\n"  // impossible latitude
                                  "2,22.3,114.2,20,-1,3\n"   // non-positive sigma
                                  "3,nan,114.2,20,1.5,3\n"   // NaN
                                  "4,22.3,114.2,,1.5,3\n"    // no altitude: kept, planar
                                  "5,22.3,114.2,20,1.5\n";   // missing field
  const GnssFile f = readGnssCsv((dir / "f.csv").string(), "vertex");
  ASSERT_EQ(f.fixes.size(), 2u);
  EXPECT_EQ(f.fixes[0].vertex, 0);
  EXPECT_FALSE(f.fixes[1].has_altitude);
  ASSERT_EQ(f.skipped.size(), 4u);
  EXPECT_NE(f.skipped[0].find("f.csv:3:"), std::string::npos) << f.skipped[0];
  EXPECT_NE(f.skipped[1].find("sigma"), std::string::npos);
  std::ofstream(dir / "g.csv") << "id,lat,lon\n";
  EXPECT_THROW(readGnssCsv((dir / "g.csv").string(), "vertex"), std::runtime_error);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace barymap::io
