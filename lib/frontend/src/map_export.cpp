// Front end: the outputs of `barymap map` (the map itself is assembled in map_assembly.cpp).
#include <barymap/frontend/map_export.hpp>

#include <barymap/io/atomic_file.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/las_io.hpp>
#include <barymap/io/point_cloud_io.hpp>
#include <barymap/io/report.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>

namespace barymap::frontend {

namespace {

void drawLine(io::RgbImage& img, double x0, double y0, double x1, double y1, std::uint8_t r, std::uint8_t g,
              std::uint8_t b, int thickness) {
  const int steps = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))),
              y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
    for (int dx = -thickness / 2; dx <= thickness / 2; ++dx)
      for (int dy = -thickness / 2; dy <= thickness / 2; ++dy) img.set(x + dx, y + dy, r, g, b);
  }
}

void writePreview(const std::string& path, const MappingResult& result, const AssembledMap& map, int size) {
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (const ScanRecord& scan : result.scans) {
    const Eigen::Isometry3d& T = scan.T_world;
    xmin = std::min(xmin, T.translation().x()), xmax = std::max(xmax, T.translation().x());
    ymin = std::min(ymin, T.translation().y()), ymax = std::max(ymax, T.translation().y());
  }
  // Frame the trajectory with a margin of map around it (at most 30 % more each side).
  const double span = std::max({xmax - xmin, ymax - ymin, 1.0});
  xmin -= 0.3 * span, xmax += 0.3 * span, ymin -= 0.3 * span, ymax += 0.3 * span;
  const double scale = (size - 1) / std::max(xmax - xmin, ymax - ymin);
  auto px = [&](double x) { return (x - xmin) * scale; };
  auto py = [&](double y) { return (size - 1) - (y - ymin) * scale; };
  io::RgbImage img(size, size);
  std::vector<int> density(static_cast<size_t>(size) * size, 0);
  map.forEachBlock([&](const io::PointXYZI* p, size_t n) {
    for (const io::PointXYZI* end = p + n; p != end; ++p) {
      const int x = static_cast<int>(px(p->x)), y = static_cast<int>(py(p->y));
      if (x >= 0 && y >= 0 && x < size && y < size) ++density[static_cast<size_t>(y) * size + x];
    }
  });
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const int d = density[static_cast<size_t>(y) * size + x];
      const auto v = static_cast<std::uint8_t>(d ? std::min(255.0, 60.0 + 40.0 * std::log1p(d)) : 0);
      img.set(x, y, v, v, v);
    }
  for (size_t k = 1; k < result.scans.size(); ++k) {
    const auto& a = result.scans[k - 1].T_world.translation();
    const auto& b = result.scans[k].T_world.translation();
    drawLine(img, px(a.x()), py(a.y()), px(b.x()), py(b.y()), 230, 40, 40, 2);
  }
  for (const LoopAttempt& l : result.loops) {
    if (!l.accepted) continue;
    const auto& a = result.scans[static_cast<size_t>(l.query_scan)].T_world.translation();
    const auto& b = result.scans[static_cast<size_t>(l.candidate_scan)].T_world.translation();
    drawLine(img, px(a.x()), py(a.y()), px(b.x()), py(b.y()), 40, 230, 40, 3);
  }
  const auto& s = result.scans.front().T_world.translation();
  for (int r = -5; r <= 5; ++r)
    for (int t = -5; t <= 5; ++t)
      if (r * r + t * t <= 25) img.set(static_cast<int>(px(s.x())) + r, static_cast<int>(py(s.y())) + t, 60, 120, 255);
  io::writePng(path, img);
}

}  // namespace

double lasIntensityScale(float top) {
  if (top <= 1.0f) return 65535.0;
  if (top <= 255.0f) return 65535.0 / 255.0;
  if (top <= 65535.0f) return 1.0;
  return 65535.0 / top;
}

namespace {

// map.las from the map's blocks: in UTM (a first pass finds the bounds the header needs) or in the
// map's frame.
void writeMapLas(const std::string& path, const AssembledMap& map, const io::Georeference* georef, MapOutputs& out) {
  out.las_intensity_scale = lasIntensityScale(map.maxIntensity());
  io::LasOptions options;
  std::optional<io::UtmProjection> utm;
  if (georef) {
    utm.emplace(*georef);
    options.wkt = io::utmWkt(utm->zone(), utm->north());
    out.las_crs = "EPSG:" + std::to_string((utm->north() ? 32600 : 32700) + utm->zone());
  } else {
    options.wkt = io::localWkt("barymap map frame (the first scan's)");
    out.las_crs = "local";
  }
  const auto toLas = [&](const io::PointXYZI& p) {
    io::LasPoint q;
    const Eigen::Vector3d enu(p.x, p.y, p.z);
    q.xyz = utm ? (*utm)(enu) : enu;  // UTM with the ellipsoidal height, as the CRS says
    const double v = std::isfinite(p.intensity) ? p.intensity * out.las_intensity_scale : 0.0;
    q.intensity = static_cast<std::uint16_t>(std::clamp(std::lround(v), 0L, 65535L));
    return q;
  };
  Eigen::Vector3d lo = map.lo(), hi = map.hi();
  if (georef && map.size()) {
    lo.setConstant(std::numeric_limits<double>::infinity()), hi = -lo;
    map.forEachBlock([&](const io::PointXYZI* p, size_t n) {
      for (const io::PointXYZI* end = p + n; p != end; ++p) {
        const Eigen::Vector3d q = toLas(*p).xyz;
        lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
      }
    });
  }
  io::writeLas(
      path, map.size(), lo, hi,
      [&](const io::LasBlock& block) {
        std::vector<io::LasPoint> points;
        map.forEachBlock([&](const io::PointXYZI* p, size_t n) {
          points.resize(n);
          for (size_t k = 0; k < n; ++k) points[k] = toLas(p[k]);
          block(points.data(), n);
        });
      },
      options);
}

// One row per scan at its optimised pose, in the zone of the origin (as map.las).
void writeTrajectoryUtm(const std::string& path, const MappingResult& result, const io::Georeference& georef) {
  const io::UtmProjection utm(georef);
  io::writeFileAtomically(path, [&](std::ostream& os) {
    os << "scan,time,zone,hemisphere,easting,northing,alt\n";
    char row[200];
    for (size_t k = 0; k < result.scans.size(); ++k) {
      const Eigen::Vector3d p = utm(result.scans[k].T_world.translation());
      std::snprintf(row, sizeof row, "%zu,%.6f,%d,%s,%.4f,%.4f,%.4f\n", k, result.scans[k].file.time, utm.zone(),
                    utm.north() ? "N" : "S", p.x(), p.y(), p.z());
      os << row;
    }
  });
}

}  // namespace

MapOutputs writeMappingOutputs(const std::string& out_dir, const MappingResult& result, const AssembledMap& map,
                               const MappingConfig& config, const io::Georeference* georef, bool utm_trajectory) {
  namespace fs = std::filesystem;
  fs::create_directories(out_dir);
  const fs::path dir(out_dir);
  MapOutputs out;
  const MapFormats& formats = config.map.format;
  const io::PointBlocks points = [&](const io::PointBlock& block) { map.forEachBlock(block); };
  if (formats.pcd) {
    io::writePcdBinary((dir / "map.pcd").string(), map.size(), points);
    out.files.push_back("map.pcd");
  }
  if (formats.ply) {
    io::writePlyBinary((dir / "map.ply").string(), map.size(), points);
    out.files.push_back("map.ply");
  }
  if (formats.las) {
    writeMapLas((dir / "map.las").string(), map, georef, out);
    out.files.push_back("map.las");
  }
  const std::vector<Eigen::Isometry3d> poses = result.poses();
  io::writeTrajectoryKitti((dir / "poses_kitti.txt").string(), poses);
  std::vector<double> stamps;
  for (const ScanRecord& s : result.scans) stamps.push_back(s.file.time);
  io::writeTrajectoryTum((dir / "trajectory_tum.txt").string(), stamps, poses);
  io::writeGraph((dir / "graph.g2o").string(), result.graph, io::GraphFormat::G2o);
  writePreview((dir / "preview.png").string(), result, map, config.map.preview_size);
  out.files.insert(out.files.end(), {"poses_kitti.txt", "trajectory_tum.txt", "graph.g2o", "preview.png"});
  if (utm_trajectory && georef) {
    writeTrajectoryUtm((dir / "trajectory_utm.csv").string(), result, *georef);
    out.files.push_back("trajectory_utm.csv");
  }
  return out;
}

}  // namespace barymap::frontend
