// Front end, end to end: `barymap simulate` then `barymap map`, checked against the simulator's
// ground truth and world; and the shared real sequence against its reference poses when present.
#include <barymap/backend/metrics.hpp>
#include <barymap/frontend/scan_source.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/point_cloud_io.hpp>
#include <barymap/io/scan_readers.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include <yaml-cpp/yaml.h>
#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include "../io/las_spec_reader.hpp"

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <tuple>

namespace {

namespace fs = std::filesystem;

using barymap::test::run;
using barymap::test::slurp;

TEST(MappingEndToEnd, SimulatedTwoLapSequenceWithACorruptScan) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_sim";
  fs::remove_all(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 7 --quiet", dir.string() + ".sim.log"), 0)
      << slurp(dir.string() + ".sim.log");
  std::ofstream(dir / "seq" / "scans" / "000040.pcd") << "corrupted by the test";
  // A skipped scan makes the run partial: every output written, exit code 3.
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string(), dir.string() + ".map.log"),
            3)
      << slurp(dir.string() + ".map.log");
  const std::string log = slurp(dir.string() + ".map.log");
  EXPECT_NE(log.find("skipped 000040.pcd"), std::string::npos) << log;
  EXPECT_NE(log.find("the map is partial"), std::string::npos) << log;
  EXPECT_NE(log.find("scans/s"), std::string::npos) << "progress expected on stderr";

  // Poses: one per input scan, against the ground truth.
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string());
  const auto gt = barymap::io::readTrajectory((dir / "seq" / "ground_truth_kitti.txt").string());
  ASSERT_EQ(est.T_world_pose.size(), 150u);
  const double ate = barymap::backend::absoluteTrajectoryError(est.T_world_pose, gt.T_world_pose).rmse;
  const double unaligned = barymap::backend::absoluteTrajectoryError(est.T_world_pose, gt.T_world_pose, false).rmse;
  EXPECT_LT(ate, 0.10);        // the path is ~200 m: 0.05 %
  EXPECT_LT(unaligned, 0.20);  // world = the first scan's frame, as the ground truth
  // The interpolated pose of the corrupt scan lies between its neighbours' true poses.
  EXPECT_LT((est.T_world_pose[40].translation() - gt.T_world_pose[40].translation()).norm(), 0.5);

  // The report: loops found, the skipped file listed.
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  EXPECT_EQ(report["scans"].as<int>(), 150);
  EXPECT_EQ(report["skipped"].as<int>(), 1);
  EXPECT_EQ(report["status"].as<std::string>(), "partial");
  EXPECT_EQ(report["skipped_files"][0]["file"].as<std::string>(), "000040.pcd");
  EXPECT_GE(report["loops"]["accepted"].as<int>(), 5);
  // The peak as each phase ended only rises, and the last phase's is the run's.
  const double peak = report["peak_memory_mb"].as<double>();
  EXPECT_GT(peak, 0.0);
  double before = 0.0;
  for (const char* phase : {"mapping", "map assembly", "write outputs"}) {
    ASSERT_TRUE(report["peak_memory_mb_after"][phase]) << phase;
    const double mb = report["peak_memory_mb_after"][phase].as<double>();
    EXPECT_GE(mb, before) << phase;
    before = mb;
  }
  EXPECT_LE(before, peak);
  EXPECT_GT(before, 0.5 * peak);
  EXPECT_TRUE(report["stage_seconds"]["odometry registration"]);
  // graph.g2o is the graph that was solved: the odometry chain and the accepted loops, less any
  // loop the back end left out as an outlier.
  const barymap::io::LoadedGraph graph = barymap::io::readGraph((dir / "out" / "graph.g2o").string());
  EXPECT_EQ(graph.graph.numNodes(), report["keyframes"].as<int>());
  EXPECT_EQ(graph.graph.numEdges(), report["keyframes"].as<int>() - 1 + report["loops"]["accepted"].as<int>() -
                                        report["loops_rejected_as_outliers"].as<int>());

  // The map loads and its points lie on the world's surfaces.
  barymap::frontend::Cloud map;
  std::string error;
  ASSERT_TRUE(barymap::frontend::readScan((dir / "out" / "map.pcd").string(), map, error)) << error;
  ASSERT_GT(map.size(), 100000u);
  barymap::sim::LidarSimOptions o;
  o.seed = 7;
  const barymap::sim::ProceduralWorld world(o);
  const auto truth = barymap::sim::simulatedTrajectory(o);
  std::vector<double> distances;
  for (size_t k = 0; k < map.size(); k += map.size() / 3000) {
    // The map is in the first scan's frame; the world is the simulator's.
    const Eigen::Vector3d p = truth[0] * map[k].getVector3fMap().cast<double>();
    distances.push_back(world.distanceToSurface(p));
  }
  std::sort(distances.begin(), distances.end());
  EXPECT_LT(distances[distances.size() / 2], 0.05);
  EXPECT_LT(distances[distances.size() * 95 / 100], 0.20);

  EXPECT_EQ(slurp(dir / "out" / "preview.png").substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  for (const char* f : {"trajectory_tum.txt", "graph.g2o", "config_used.yaml"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  fs::remove_all(dir);
}

TEST(MappingEndToEnd, GnssPutsTheMapInEnuAtTheRecordedOriginAndKeepsItsShape) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_gnss";
  fs::remove_all(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 5 --quiet", dir.string() + ".sim.log"), 0);
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string() + " --quiet --gnss " +
                    (dir / "seq" / "gnss.csv").string(),
                dir.string() + ".map.log"),
            0)
      << slurp(dir.string() + ".map.log");
  const YAML::Node georef = YAML::LoadFile((dir / "out" / "georef.yaml").string());
  const barymap::io::Georeference ours{georef["origin"]["lat"].as<double>(), georef["origin"]["lon"].as<double>(),
                                       georef["origin"]["alt"].as<double>()};
  // The report and georef.yaml give the same origin, to the last bit.
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  EXPECT_EQ(report["georef"]["lat"].as<double>(), ours.lat0);
  EXPECT_EQ(report["georef"]["lon"].as<double>(), ours.lon0);
  EXPECT_EQ(report["georef"]["alt"].as<double>(), ours.alt0);
  // The simulator's world is ENU at its own origin: compare there, with no alignment.
  barymap::sim::LidarSimOptions o;
  o.seed = 5;
  const barymap::io::Georeference sim_frame{o.origin_lat, o.origin_lon, o.origin_alt};
  const auto truth = barymap::sim::simulatedTrajectory(o);
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string());
  ASSERT_EQ(est.T_world_pose.size(), truth.size());
  double sum = 0;
  for (size_t k = 0; k < truth.size(); ++k) {
    double lat, lon, alt;
    ours.toGeodetic(est.T_world_pose[k].translation(), lat, lon, alt);
    sum += (sim_frame.toEnu(lat, lon, alt) - truth[k].translation()).squaredNorm();
  }
  const double ate = std::sqrt(sum / truth.size());
  // 30 fixes at 0.5 m / 1 m over a 24 x 16 m loop leave ~0.02 rad of tilt and ~0.1 m of offset:
  // 0.3-0.5 m is what the geometry allows (measured 0.45 m).
  EXPECT_LT(ate, 0.6) << "fixes have sigma 0.5 m / 1 m";
  EXPECT_EQ(report["gnss_fixes_matched"].as<int>(), 30);
  EXPECT_EQ(report["gnss_fixes_unmatched"].as<int>(), 0);
  std::printf("GNSS-fused map: ATE in the simulator's ENU frame, no alignment: %.3f m\n", ate);
  // The fixes place the map; they must not bend it. Its shape (ATE after an SE(3) alignment)
  // stays near the map made without them, whose odometry is far better than 0.5 m fixes locally.
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "no_gnss").string() + " --quiet",
                dir.string() + ".map.log"),
            0)
      << slurp(dir.string() + ".map.log");
  const auto gt = barymap::io::readTrajectory((dir / "seq" / "ground_truth_kitti.txt").string()).T_world_pose;
  const auto no_gnss = barymap::io::readTrajectory((dir / "no_gnss" / "poses_kitti.txt").string()).T_world_pose;
  const double shape = barymap::backend::absoluteTrajectoryError(est.T_world_pose, gt).rmse;
  const double shape_without = barymap::backend::absoluteTrajectoryError(no_gnss, gt).rmse;
  EXPECT_LT(shape, 2 * shape_without + 0.01) << "with the fixes " << shape << " m, without " << shape_without << " m";
  std::printf("shape (SE(3)-aligned ATE): with the fixes %.4f m, without %.4f m\n", shape, shape_without);
  fs::remove_all(dir);
}

TEST(MappingEndToEnd, BadInputIsAClearError) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_bad";
  fs::remove_all(dir);
  fs::create_directories(dir / "empty");
  EXPECT_NE(run("map " + (dir / "missing").string() + " -o " + (dir / "out").string(), dir / "a.log"), 0);
  EXPECT_NE(slurp(dir / "a.log").find("does not exist"), std::string::npos) << slurp(dir / "a.log");
  EXPECT_NE(run("map " + (dir / "empty").string() + " -o " + (dir / "out").string(), dir / "b.log"), 0);
  EXPECT_NE(slurp(dir / "b.log").find("no scans"), std::string::npos) << slurp(dir / "b.log");
  std::ofstream(dir / "empty" / "0.pcd") << "garbage";
  EXPECT_NE(run("map " + (dir / "empty").string() + " -o " + (dir / "out").string(), dir / "c.log"), 0);
  EXPECT_NE(slurp(dir / "c.log").find("could be read"), std::string::npos) << slurp(dir / "c.log");
  EXPECT_NE(slurp(dir / "c.log").find("0.pcd: "), std::string::npos) << slurp(dir / "c.log");  // which, and why
  EXPECT_EQ(run("map " + (dir / "empty").string() + " -o x --set registration.methd=icp", dir / "d.log"), 2);
  EXPECT_NE(slurp(dir / "d.log").find("registration.methd"), std::string::npos) << slurp(dir / "d.log");
  EXPECT_FALSE(fs::exists(dir / "out" / "map.pcd"));
  fs::remove_all(dir);
}

// Every map format of one run holds the same points: map.ply (read by barymap's own PLY reader,
// not PCL's, and by Open3D when it is installed), map.las (read by a reader written from the LAS
// specification, and by laspy when installed) in UTM with its CRS, within 1 mm of the UTM values
// of map.pcd's points computed here with GeographicLib from georef.yaml's origin.
TEST(MappingEndToEnd, MapFormatsPlyAndLasInUtmAgreeWithThePcd) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_formats";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 150 --seed 5 --quiet", dir / "sim.log"), 0);
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string() + " --quiet --utm --gnss " +
                    (dir / "seq" / "gnss.csv").string() + " --set map.format=las,pcd,ply",
                dir / "map.log"),
            0)
      << slurp(dir / "map.log");
  const auto pcd = barymap::io::readPcd((dir / "out" / "map.pcd").string());
  const auto ply = barymap::io::readPly((dir / "out" / "map.ply").string());
  ASSERT_GT(pcd.size(), 10000u);
  ASSERT_EQ(ply.size(), pcd.size());
  for (size_t k = 0; k < pcd.size(); ++k) {
    ASSERT_EQ(ply[k].x, pcd[k].x) << k;
    ASSERT_EQ(ply[k].y, pcd[k].y) << k;
    ASSERT_EQ(ply[k].z, pcd[k].z) << k;
    ASSERT_EQ(ply[k].intensity, pcd[k].intensity) << k;
  }
  const YAML::Node georef = YAML::LoadFile((dir / "out" / "georef.yaml").string());
  const double lat0 = georef["origin"]["lat"].as<double>(), lon0 = georef["origin"]["lon"].as<double>(),
               alt0 = georef["origin"]["alt"].as<double>();
  const GeographicLib::LocalCartesian enu(lat0, lon0, alt0, GeographicLib::Geocentric::WGS84());
  int zone;
  bool north;
  double e0, n0;
  GeographicLib::UTMUPS::Forward(lat0, lon0, zone, north, e0, n0);
  const barymap::test::LasFile las = barymap::test::readLasBySpec((dir / "out" / "map.las").string());
  ASSERT_EQ(las.points.size(), pcd.size());
  EXPECT_NE(las.wkt.find("AUTHORITY[\"EPSG\",\"" + std::to_string((north ? 32600 : 32700) + zone) + "\"]]"),
            std::string::npos)
      << las.wkt;
  double worst = 0.0, max_intensity = 0.0;
  for (size_t k = 0; k < pcd.size(); ++k) {
    double lat, lon, h, e, n, gamma, scale;
    int z;
    bool nh;
    enu.Reverse(pcd[k].x, pcd[k].y, pcd[k].z, lat, lon, h);
    GeographicLib::UTMUPS::Forward(lat, lon, z, nh, e, n, gamma, scale, zone);
    worst = std::max(worst, (las.points[k].xyz - Eigen::Vector3d(e, n, h)).cwiseAbs().maxCoeff());
    max_intensity = std::max<double>(max_intensity, pcd[k].intensity);
  }
  EXPECT_LT(worst, 0.001) << "LAS coordinates against UTM of the PCD's points";
  // Intensity: the report's scale maps the PCD's values onto 16 bits.
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  const double intensity_scale = report["las"]["intensity_scale"].as<double>();
  EXPECT_EQ(report["las"]["crs"].as<std::string>(), "EPSG:" + std::to_string((north ? 32600 : 32700) + zone));
  for (size_t k = 0; k < pcd.size(); k += 97)
    EXPECT_NEAR(las.points[k].intensity, pcd[k].intensity * intensity_scale, 0.5 + 1e-9) << k;
  EXPECT_LE(max_intensity * intensity_scale, 65535.5);
  // trajectory_utm.csv: one row per scan, in the same zone.
  std::ifstream csv(dir / "out" / "trajectory_utm.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 150);

  // Independent tools, when this machine has them.
  const std::string las_path = (dir / "out" / "map.las").string(), ply_path = (dir / "out" / "map.ply").string();
  const std::string laspy = "python3 -c \"import laspy; f = laspy.read('" + las_path +
                            "'); print(len(f.points), '%.3f %.3f %.3f' % (f.x[0], f.y[0], f.z[0]))\"";
  if (std::system("python3 -c 'import laspy' 2>/dev/null") == 0) {
    ASSERT_EQ(std::system((laspy + " > " + (dir / "laspy.txt").string()).c_str()), 0);
    std::istringstream got(slurp(dir / "laspy.txt"));
    size_t count;
    double x, y, zz;
    got >> count >> x >> y >> zz;
    EXPECT_EQ(count, pcd.size());
    EXPECT_NEAR(x, las.points[0].xyz.x(), 1e-3);
    EXPECT_NEAR(y, las.points[0].xyz.y(), 1e-3);
    EXPECT_NEAR(zz, las.points[0].xyz.z(), 1e-3);
  } else {
    std::printf("laspy is not installed: map.las checked by the specification reader only\n");
  }
  bool open3d = false;
  for (const char* python : {"python3", "/usr/bin/python3"}) {
    if (std::system((std::string(python) + " -c 'import open3d' 2>/dev/null").c_str()) != 0) continue;
    const std::string o3d = std::string(python) + " -c \"import open3d as o; p = o.io.read_point_cloud('" + ply_path +
                            "'); print(len(p.points), '%.4f' % p.points[0][0])\" > " + (dir / "o3d.txt").string();
    ASSERT_EQ(std::system(o3d.c_str()), 0);
    std::istringstream got(slurp(dir / "o3d.txt"));
    size_t count;
    double x;
    got >> count >> x;
    EXPECT_EQ(count, pcd.size());
    EXPECT_NEAR(x, pcd[0].x, 1e-4);
    open3d = true;
    break;
  }
  if (!open3d) std::printf("Open3D is not installed: map.ply checked by barymap's PLY reader only\n");
  fs::remove_all(dir);
}

// Without GNSS map.las is in the map's frame (a local CRS): the PCD's points to 1 mm.
TEST(MappingEndToEnd, LocalLasMatchesThePcd) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_las_local";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 12 --seed 2 --quiet", dir / "sim.log"), 0);
  ASSERT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string() +
                    " --quiet --allow-degraded --set map.format=pcd,las",
                dir / "map.log"),
            0)
      << slurp(dir / "map.log");
  EXPECT_FALSE(fs::exists(dir / "out" / "map.ply"));
  const auto pcd = barymap::io::readPcd((dir / "out" / "map.pcd").string());
  const barymap::test::LasFile las = barymap::test::readLasBySpec((dir / "out" / "map.las").string());
  ASSERT_EQ(las.points.size(), pcd.size());
  double worst = 0.0;
  for (size_t k = 0; k < pcd.size(); ++k)
    worst = std::max(worst, (las.points[k].xyz - Eigen::Vector3d(pcd[k].x, pcd[k].y, pcd[k].z)).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 0.0005 + 1e-6);
  EXPECT_EQ(las.wkt.rfind("LOCAL_CS[", 0), 0u) << las.wkt;
  // A bad format is a usage error naming it.
  EXPECT_EQ(
      run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "o2").string() + " --set map.format=pcd,lass",
          dir / "bad.log"),
      2);
  EXPECT_NE(slurp(dir / "bad.log").find("(did you mean las?)"), std::string::npos) << slurp(dir / "bad.log");
  fs::remove_all(dir);
}

// nuScenes-style .bin scans (x y z intensity ring) map to the same poses as PCD scans of the same
// points with input.bin_fields 5; with the default (4) the run warns that they look like 5 floats
// per point, although every size divides by 16 too.
TEST(MappingEndToEnd, FiveFieldBinScansMapLikeTheirPcdAndTheDefaultWarns) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_bin5";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " --scans 12 --seed 3 --quiet", dir / "sim.log"), 0);
  for (const char* folder : {"bin", "pcd"}) {
    fs::create_directories(dir / folder / "scans");
    fs::copy_file(dir / "seq" / "times.txt", dir / folder / "times.txt");
  }
  for (const auto& entry : fs::directory_iterator(dir / "seq" / "scans")) {
    auto points = barymap::io::readPcd(entry.path().string());
    points.resize(points.size() - points.size() % 4);  // so that 20 bytes per point also divide by 16
    std::ofstream out(dir / "bin" / "scans" / entry.path().filename().replace_extension(".bin"), std::ios::binary);
    for (size_t k = 0; k < points.size(); ++k) {
      const float v[5] = {points[k].x, points[k].y, points[k].z, points[k].intensity, static_cast<float>(k % 64)};
      out.write(reinterpret_cast<const char*>(v), sizeof v);
    }
    barymap::io::writePcdBinary((dir / "pcd" / "scans" / entry.path().filename()).string(), points);
  }
  const std::string flags = " --quiet --allow-degraded";
  EXPECT_EQ(
      run("map " + (dir / "bin" / "scans").string() + " -o " + (dir / "wrong").string() + flags, dir / "wrong.log"), 0);
  EXPECT_NE(slurp(dir / "wrong.log").find("looks like 5 floats per point"), std::string::npos)
      << slurp(dir / "wrong.log");
  ASSERT_EQ(run("map " + (dir / "bin" / "scans").string() + " -o " + (dir / "bin5").string() + flags +
                    " --set input.bin_fields=5",
                dir / "bin5.log"),
            0)
      << slurp(dir / "bin5.log");
  EXPECT_EQ(slurp(dir / "bin5.log").find("looks like"), std::string::npos) << slurp(dir / "bin5.log");
  ASSERT_EQ(
      run("map " + (dir / "pcd" / "scans").string() + " -o " + (dir / "pcd_out").string() + flags, dir / "pcd.log"), 0);
  const auto bin = barymap::io::readTrajectory((dir / "bin5" / "poses_kitti.txt").string());
  const auto pcd = barymap::io::readTrajectory((dir / "pcd_out" / "poses_kitti.txt").string());
  ASSERT_EQ(bin.T_world_pose.size(), 12u);
  ASSERT_EQ(pcd.T_world_pose.size(), 12u);
  EXPECT_LT(barymap::backend::absoluteTrajectoryError(bin.T_world_pose, pcd.T_world_pose, false).max, 1e-9);
  fs::remove_all(dir);
}

// The honest outcome: a run either maps within 1 % of its path or ends with exit code 3,
// "status": "degraded" in the report, the degraded scans named on stderr and every output written;
// --allow-degraded turns the code into 0. Checked on 20 town scans 7 m apart at 10 Hz (70 m/s
// with 60 degree turns between scans: beyond the motion bounds, so it must say degraded).
void expectAccurateOrDegraded(const std::string& name, const std::string& simulate_args) {
  const fs::path dir = barymap::test::scratchDir() / ("barymap_e2e_" + name);
  fs::remove_all(dir);
  ASSERT_EQ(run("simulate " + (dir / "seq").string() + " " + simulate_args + " --quiet", dir.string() + ".sim.log"), 0)
      << slurp(dir.string() + ".sim.log");
  const int code = run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string() + " --quiet",
                       dir.string() + ".log");
  const std::string log = slurp(dir.string() + ".log");
  for (const char* f : {"map.pcd", "poses_kitti.txt", "trajectory_tum.txt", "graph.g2o", "report.json"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string());
  const auto gt = barymap::io::readTrajectory((dir / "seq" / "ground_truth_kitti.txt").string());
  double path = 0.0;
  for (size_t k = 1; k < gt.T_world_pose.size(); ++k)
    path += (gt.T_world_pose[k].translation() - gt.T_world_pose[k - 1].translation()).norm();
  const double ate = barymap::backend::absoluteTrajectoryError(est.T_world_pose, gt.T_world_pose).rmse;
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  ASSERT_TRUE(code == 0 || code == 3) << log;
  if (code == 0) {
    EXPECT_LE(ate, 0.01 * path) << "exit 0 but ATE " << ate << " m over " << path << " m\n" << log;
    EXPECT_EQ(report["status"].as<std::string>(), "ok");
  } else {
    EXPECT_EQ(report["status"].as<std::string>(), "degraded");
    EXPECT_GT(report["degraded_scan_ranges"].size(), 0u);
    EXPECT_NE(log.find("degraded"), std::string::npos) << log;
    EXPECT_EQ(
        run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out2").string() + " --quiet --allow-degraded",
            dir.string() + ".2.log"),
        0)
        << slurp(dir.string() + ".2.log");
  }
  std::printf("[ %s ] exit %d, ATE %.3f m over %.1f m (%.2f %%)\n", name.c_str(), code, ate, path, 100 * ate / path);
  fs::remove_all(dir);
}

TEST(MappingEndToEnd, SparseTownScansMapWithinOnePercentOrSayDegraded) {
  expectAccurateOrDegraded("sparse20", "--scans 20");
}

// The hard regimes of vehicle drives, each mapped with the defaults to within 1 % of its path
// (ATE, SE(3)-aligned) with the median per-scan step error below 5 cm: keyframe-only scans 7 m
// apart and irregular in time with a 20 s stop; a bare road (rails, poles and trees only); a
// 16-beam sensor with a blocked sector, range noise growing with range and dropouts; 30 m/s with
// scans 10 m apart.
double expectWithinOnePercent(const std::string& name, const std::string& simulate_args,
                              const std::string& map_args = "") {
  const fs::path dir = barymap::test::scratchDir() / ("barymap_e2e_" + name);
  fs::remove_all(dir);
  EXPECT_EQ(run("simulate " + (dir / "seq").string() + " " + simulate_args + " --quiet", dir.string() + ".sim.log"), 0)
      << slurp(dir.string() + ".sim.log");
  EXPECT_EQ(run("map " + (dir / "seq" / "scans").string() + " -o " + (dir / "out").string() + " --quiet " + map_args,
                dir.string() + ".log"),
            0)
      << slurp(dir.string() + ".log");
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string()).T_world_pose;
  const auto gt = barymap::io::readTrajectory((dir / "seq" / "ground_truth_kitti.txt").string()).T_world_pose;
  EXPECT_EQ(est.size(), gt.size());
  if (est.size() != gt.size() || gt.size() < 2) return std::numeric_limits<double>::infinity();
  double path = 0.0;
  std::vector<double> step_errors;
  for (size_t k = 1; k < gt.size(); ++k) {
    path += (gt[k].translation() - gt[k - 1].translation()).norm();
    step_errors.push_back(
        ((gt[k - 1].inverse() * gt[k]).translation() - (est[k - 1].inverse() * est[k]).translation()).norm());
  }
  std::sort(step_errors.begin(), step_errors.end());
  const double median = step_errors[step_errors.size() / 2];
  const double ate = barymap::backend::absoluteTrajectoryError(est, gt).rmse;
  EXPECT_LE(ate, 0.01 * path) << "ATE " << ate << " m over " << path << " m";
  EXPECT_LE(median, 0.05);
  std::printf("[ %s ] ATE %.3f m over %.1f m (%.2f %%), median step error %.3f m\n", name.c_str(), ate, path,
              100 * ate / path, median);
  fs::remove_all(dir);
  return ate;
}

TEST(MappingEndToEnd, KeyframeOnlyDriveWithAStop) {
  expectWithinOnePercent("drive_stop", "--route drive --scans 80 --spacing 7 --stop 20");
}

// A recording cut from a longer drive: the first scan is already at 15 m/s, keyframes 7 m apart,
// and the first step has no velocity to predict from.
TEST(MappingEndToEnd, KeyframeOnlyDriveRecordedAtSpeed) {
  expectWithinOnePercent("drive_moving", "--route drive --scans 80 --spacing 7 --start-speed 15");
}

TEST(MappingEndToEnd, BareRoadOfRailsPolesAndTrees) {
  expectWithinOnePercent("drive_bare", "--route drive --scans 80 --spacing 7 --roadside 0");
}

TEST(MappingEndToEnd, SixteenBeamsBlockedSectorNoiseAndDropouts) {
  expectWithinOnePercent("drive_16",
                         "--route drive --scans 80 --spacing 7 --beams 16 --blocked-sector 90 "
                         "--range-noise-per-m 0.001 --dropout 0.1");
}

// Sweeps of 0.1 s at 15 m/s, with per-point time: deskewed (the default) within 1 %, and at most
// half the error of the same run without deskewing.
TEST(MappingEndToEnd, MotionDistortedSweepsWithPerPointTime) {
  const std::string sim = "--route drive --scans 80 --spacing 7 --sweep 0.1";
  const double deskewed = expectWithinOnePercent("drive_sweep", sim);
  const double raw = expectWithinOnePercent("drive_sweep_raw", sim, "--set preprocess.deskew=false");
  EXPECT_LT(deskewed, 0.5 * raw);
}

// A 3.2 km drive that revisits its first 400 m: within 1 %, and it closes its loop (accepted loops,
// none between places more than 10 m apart in truth, none left out as outliers).
TEST(MappingEndToEnd, ThreeKilometreRouteClosesItsLoop) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_e2e_km";
  const std::string seq = (dir / "seq").string();
  fs::remove_all(dir);
  ASSERT_EQ(run("simulate " + seq + " --route drive --length 1000 --width 400 --scans 450 --spacing 7 --quiet",
                dir.string() + ".sim.log"),
            0);
  ASSERT_EQ(run("map " + seq + "/scans -o " + (dir / "out").string() + " --quiet", dir.string() + ".log"), 0)
      << slurp(dir.string() + ".log");
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string()).T_world_pose;
  const auto gt = barymap::io::readTrajectory(seq + "/ground_truth_kitti.txt").T_world_pose;
  EXPECT_LE(barymap::backend::absoluteTrajectoryError(est, gt).rmse, 31.0);
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  EXPECT_GE(report["loops"]["accepted"].as<int>(), 3);
  EXPECT_EQ(report["loops_rejected_as_outliers"].as<int>(), 0);
  for (const auto& attempt : report["loops"]["attempts"]) {
    if (!attempt["accepted"].as<bool>()) continue;
    const auto a = attempt["query_scan"].as<size_t>(), b = attempt["candidate_scan"].as<size_t>();
    EXPECT_LE((gt[a].translation() - gt[b].translation()).norm(), 10.0) << "false loop " << a << "-" << b;
  }
  // The map spans ~1000 x 400 m: more 0.1 m voxels than PCL's grid can index (2^31), and it is
  // filtered all the same: one point per voxel, each inside its voxel.
  barymap::frontend::Cloud map;
  std::string error;
  ASSERT_TRUE(barymap::frontend::readScan((dir / "out" / "map.pcd").string(), map, error)) << error;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  std::set<std::tuple<long, long, long>> voxels;
  for (const auto& p : map) {
    lo = lo.cwiseMin(p.getVector3fMap()), hi = hi.cwiseMax(p.getVector3fMap());
    voxels.insert(
        {std::lround(std::floor(p.x / 0.1)), std::lround(std::floor(p.y / 0.1)), std::lround(std::floor(p.z / 0.1))});
  }
  const Eigen::Vector3d cells = ((hi - lo).cast<double>() / 0.1).array() + 1.0;
  EXPECT_GT(cells.prod(), 2147483648.0);
  EXPECT_GT(map.size(), 100000u);
  EXPECT_GE(static_cast<double>(voxels.size()), 0.999 * static_cast<double>(map.size()));
  fs::remove_all(dir);
}

TEST(MappingEndToEnd, ThirtyMetresPerSecondScansTenMetresApart) {
  expectWithinOnePercent("drive_fast", "--route drive --scans 120 --speed 30 --spacing 10");
}

TEST(MappingEndToEnd, SharedLivoxSequenceMatchesItsReference) {
  const std::string data = std::string(BARYMAP_SHARED_DIR) + "/data/lidar/fastlivo_hku1_avia";
  if (!fs::exists(data + "/Scans")) GTEST_SKIP() << "shared Livox sequence not found at " << data;
  const fs::path out = barymap::test::scratchDir() / "barymap_e2e_livox";
  fs::remove_all(out);
  ASSERT_EQ(run("map " + data + "/Scans -o " + out.string() + " --quiet", out.string() + ".log"), 0)
      << slurp(out.string() + ".log");
  const auto est = barymap::io::readTrajectory((out / "poses_kitti.txt").string());
  const auto ref = barymap::io::readTrajectory(data + "/optimized_poses.txt");
  ASSERT_EQ(est.T_world_pose.size(), 314u);
  EXPECT_LE(barymap::backend::absoluteTrajectoryError(est.T_world_pose, ref.T_world_pose).rmse, 0.30);
  const YAML::Node report = YAML::LoadFile((out / "report.json").string());
  EXPECT_GE(report["loops"]["accepted"].as<int>(), 1);
  for (const auto& attempt : report["loops"]["attempts"]) {
    if (!attempt["accepted"].as<bool>()) continue;
    const auto a = attempt["query_scan"].as<size_t>(), b = attempt["candidate_scan"].as<size_t>();
    EXPECT_LE((ref.T_world_pose[a].translation() - ref.T_world_pose[b].translation()).norm(), 2.0)
        << "false loop " << a << "-" << b;
  }
  fs::remove_all(out);
}

// The shared Ouster car drive (FAST-LIO keyframes metres and seconds apart): every step is
// registered with the defaults (before the overlap followed the recent matches, the first step's
// 0.35 inlier ratio failed a fixed 0.5 and 330 of 331 scans were degraded). Scored on the
// stretches where its reference is trustworthy (its SOURCES.md); about 15 of their steps are
// disputed by the scans themselves (docs/benchmarks.md), hence the bound on the median. The
// start, where the odometry stays near zero motion against the reference's 2-4 m a step, is
// said to be lost (exit 3), and only there.
TEST(MappingEndToEnd, SharedOusterDriveTracksEveryStep) {
  const std::string data = std::string(BARYMAP_SHARED_DIR) + "/data/lidar/mulran_riverside02_os1";
  if (!fs::exists(data + "/Scans")) GTEST_SKIP() << "shared Ouster drive not found at " << data;
  const fs::path out = barymap::test::scratchDir() / "barymap_e2e_ouster";
  fs::remove_all(out);
  ASSERT_EQ(run("map " + data + "/Scans -o " + out.string() + " --quiet", out.string() + ".log"), 3)
      << slurp(out.string() + ".log");
  const auto est = barymap::io::readTrajectory((out / "poses_kitti.txt").string());
  const auto ref = barymap::io::readTrajectory(data + "/optimized_poses.txt");
  ASSERT_EQ(est.T_world_pose.size(), 331u);
  const auto stepErrors = [&](int lo, int hi) {
    std::vector<double> errors;
    for (int a = lo; a < hi; ++a) {
      const Eigen::Isometry3d d_ref = ref.T_world_pose[a].inverse() * ref.T_world_pose[a + 1];
      const Eigen::Isometry3d d_est = est.T_world_pose[a].inverse() * est.T_world_pose[a + 1];
      errors.push_back((d_ref.inverse() * d_est).translation().norm());
    }
    std::sort(errors.begin(), errors.end());
    return errors;
  };
  std::vector<double> errors;
  for (const auto& [lo, hi] : {std::pair{37, 65}, std::pair{92, 110}, std::pair{122, 220}}) {
    const std::vector<double> part = stepErrors(lo, hi);
    errors.insert(errors.end(), part.begin(), part.end());
  }
  ASSERT_EQ(errors.size(), 144u);
  std::sort(errors.begin(), errors.end());
  EXPECT_LE(errors[errors.size() / 2], 0.10);
  EXPECT_LE(std::count_if(errors.begin(), errors.end(), [](double e) { return e > 1.0; }), 30);
  const YAML::Node report = YAML::LoadFile((out / "report.json").string());
  EXPECT_EQ(report["status"].as<std::string>(), "degraded");
  EXPECT_GE(report["keyframes"].as<int>(), 300);
  ASSERT_GE(report["lost_scan_ranges"].size(), 1u);
  for (const YAML::Node& range : report["lost_scan_ranges"]) {
    const std::string text = range.as<std::string>();
    const size_t dash = text.find('-');
    EXPECT_LE(std::stoi(dash == std::string::npos ? text : text.substr(dash + 1)), 20) << "lost at " << text;
  }
  // From scan 18 to 36 the reference (FAST-LIO's start) reads about 6 m/s; the scans themselves
  // (off-ground ICP from starts spread along the road, docs/benchmarks.md) put the car at 13-15
  // m/s, as from scan 40 on, where the two agree.
  std::vector<double> times;
  std::ifstream times_file(data + "/times.txt");
  for (double t; times_file >> t;) times.push_back(t);
  const double speed =
      (est.T_world_pose[36].translation() - est.T_world_pose[18].translation()).norm() / (times.at(36) - times.at(18));
  EXPECT_GT(speed, 13.0);
  EXPECT_LT(speed, 15.5);
  EXPECT_NE(slurp(out.string() + ".log").find("the track is lost at scans"), std::string::npos);
  fs::remove_all(out);
}

}  // namespace
