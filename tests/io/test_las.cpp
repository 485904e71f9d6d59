// I/O: map.las read back by a reader written here from the LAS 1.4 specification (R15), not from
// the writer: header fields at their offsets, the WKT VLR, PDRF 6 records.
#include <barymap/io/las_io.hpp>

#include "../support/scratch.hpp"
#include "las_spec_reader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

namespace barymap::io {
namespace {

namespace fs = std::filesystem;

TEST(Las, KilometreCoordinatesKeepMillimetresAndTheCrsIsThere) {
  // A UTM-sized cloud: 2.47e6 m northing, spread over 3 km, random sub-millimetre parts.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 3000.0);
  std::vector<LasPoint> points;
  for (int k = 0; k < 5000; ++k)
    points.push_back({Eigen::Vector3d(218000.0 + u(rng), 2472000.0 + u(rng), -20.0 + u(rng) / 30.0),
                      static_cast<std::uint16_t>(k * 13 % 65536)});
  const fs::path path = barymap::test::scratchDir() / "barymap_test.las";
  LasOptions options;
  options.wkt = utmWkt(50, true);
  writeLas(path.string(), points, options);

  const test::LasFile las = test::readLasBySpec(path.string());
  EXPECT_EQ(las.version_major, 1);
  EXPECT_EQ(las.version_minor, 4);
  EXPECT_EQ(las.point_format, 6);
  EXPECT_EQ(las.record_length, 30);
  EXPECT_TRUE(las.global_encoding & 16) << "WKT bit (required for PDRF 6)";
  ASSERT_EQ(las.points.size(), points.size());
  EXPECT_EQ(las.point_count, points.size());
  EXPECT_EQ(las.points_by_return[0], points.size());
  Eigen::Vector3d lo = points[0].xyz, hi = points[0].xyz;
  double worst = 0.0;
  for (size_t k = 0; k < points.size(); ++k) {
    worst = std::max(worst, (las.points[k].xyz - points[k].xyz).cwiseAbs().maxCoeff());
    EXPECT_EQ(las.points[k].intensity, points[k].intensity);
    EXPECT_EQ(las.points[k].return_number, 1);
    EXPECT_EQ(las.points[k].number_of_returns, 1);
    lo = lo.cwiseMin(points[k].xyz), hi = hi.cwiseMax(points[k].xyz);
  }
  EXPECT_LE(worst, 0.0005 + 1e-9) << "1 mm steps round to within half a millimetre";
  EXPECT_LT((las.min - lo).norm(), 1e-9);
  EXPECT_LT((las.max - hi).norm(), 1e-9);
  EXPECT_NE(las.wkt.find("UTM zone 50N"), std::string::npos) << las.wkt;
  EXPECT_NE(las.wkt.find("AUTHORITY[\"EPSG\",\"32650\"]"), std::string::npos) << las.wkt;
  EXPECT_NE(las.wkt.find("PARAMETER[\"central_meridian\",117]"), std::string::npos) << las.wkt;
  EXPECT_NE(utmWkt(33, false).find("PARAMETER[\"false_northing\",10000000]"), std::string::npos);
  fs::remove(path);
}

TEST(Las, NonFiniteOrTooWideIsAnErrorAndNothingIsWritten) {
  const fs::path path = barymap::test::scratchDir() / "barymap_test_bad.las";
  fs::remove(path);
  std::vector<LasPoint> points = {{Eigen::Vector3d(0, 0, 0), 0}, {Eigen::Vector3d(NAN, 0, 0), 0}};
  EXPECT_THROW(writeLas(path.string(), points, {}), std::invalid_argument);
  points[1].xyz = Eigen::Vector3d(3e6, 0, 0);  // 3e9 mm from the offset: beyond int32
  EXPECT_THROW(writeLas(path.string(), points, {}), std::invalid_argument);
  EXPECT_FALSE(fs::exists(path));
  // An empty cloud is a valid file with no points.
  writeLas(path.string(), {}, {});
  EXPECT_EQ(test::readLasBySpec(path.string()).points.size(), 0u);
  fs::remove(path);
}

}  // namespace
}  // namespace barymap::io
