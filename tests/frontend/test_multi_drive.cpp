// Front end, end to end: two drives of one simulated town (barymap simulate --drive), made into
// fragments and merged into one map, placed by GNSS or by a given transform; checked against the
// simulator's truth (where each drive started) and by how well the two drives' maps agree.
#include <barymap/io/scan_readers.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <yaml-cpp/yaml.h>

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

using barymap::test::run;
using barymap::test::slurp;

constexpr int kScans = 80;  // one lap of the block each

barymap::sim::LidarSimOptions driveOptions(std::uint32_t drive) {
  barymap::sim::LidarSimOptions o;
  o.scans = kScans;
  o.laps = 1;
  o.seed = 11;
  o.drive = drive;
  return o;
}

// Drive 0 and drive 1 of one town, each cut into two fragments; ctest runs tests in parallel
// processes, so each test has a folder of its own.
struct Town {
  fs::path dir;
  explicit Town(const std::string& name) : dir(barymap::test::scratchDir() / name) {
    fs::remove_all(dir);
    for (int d = 0; d < 2; ++d)
      EXPECT_EQ(run("simulate " + seq(d).string() + " --scans " + std::to_string(kScans) +
                        " --laps 1 --seed 11 --drive " + std::to_string(d) + " --quiet",
                    dir.string() + ".sim.log"),
                0)
          << slurp(dir.string() + ".sim.log");
  }
  ~Town() { fs::remove_all(dir); }
  fs::path seq(int d) const { return dir / ("drive" + std::to_string(d)); }
  fs::path fragment(int d, int part, bool gnss) const {
    return dir / ("frag_" + std::to_string(d) + "_" + std::to_string(part) + (gnss ? "_gnss" : ""));
  }
  // Both fragments of drive d (0:40, 40:end), with the drive's GNSS fixes or without.
  void makeFragments(int d, bool gnss) const {
    const char* ranges[] = {"0:40", "40:end"};
    for (int part = 0; part < 2; ++part) {
      const fs::path out = fragment(d, part, gnss);
      ASSERT_EQ(run("map-chunk " + (seq(d) / "scans").string() + " --range " + ranges[part] + " -o " + out.string() +
                        " --quiet" + (gnss ? " --gnss " + (seq(d) / "gnss.csv").string() : ""),
                    out.string() + ".log"),
                0)
          << slurp(out.string() + ".log");
    }
  }
  int merge(const std::string& args, const fs::path& out) const {
    return run("merge " + args + " -o " + out.string() + " --quiet", out.string() + ".log");
  }
};

// The true pose of drive 1's first scan in drive 0's first scan frame (the simulator's world).
Eigen::Isometry3d trueDrive1InDrive0() {
  return barymap::sim::simulatedTrajectory(driveOptions(0)).front().inverse() *
         barymap::sim::simulatedTrajectory(driveOptions(1)).front();
}

// The scans of drive d (every `step`-th, every `thin`-th point) placed by the merged poses.
pcl::PointCloud<pcl::PointXYZ>::Ptr driveCloud(const Town& town, int d, const std::vector<Eigen::Isometry3d>& poses,
                                               int step, int thin) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  const barymap::test::SequenceFiles files = barymap::test::sequenceFiles(town.seq(d));
  for (int k = 0; k < kScans; k += step) {
    const Eigen::Isometry3d& T = poses[static_cast<size_t>(d * kScans + k)];
    const std::vector<barymap::io::PointXYZI> points =
        barymap::io::readPcd(files.scans[static_cast<size_t>(k)].string());
    for (size_t i = 0; i < points.size(); i += static_cast<size_t>(thin)) {
      const Eigen::Vector3d p = T * Eigen::Vector3d(points[i].x, points[i].y, points[i].z);
      cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
    }
  }
  return cloud;
}

struct Agreement {
  double median = 1e9;   // metres, drive 1's points to the nearest of drive 0's, where they overlap
  double overlap = 0.0;  // share of drive 1's points within 1 m of drive 0's
};

// Map-to-map distance: each of drive 1's points to the nearest of drive 0's (both at full scan
// resolution, so the sampling adds millimetres, not decimetres).
Agreement agreement(const Town& town, const std::vector<Eigen::Isometry3d>& poses) {
  const auto a = driveCloud(town, 0, poses, 1, 1), b = driveCloud(town, 1, poses, 4, 7);
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(a);
  std::vector<double> near;
  std::vector<int> index(1);
  std::vector<float> d2(1);
  for (const pcl::PointXYZ& p : b->points)
    if (tree.nearestKSearch(p, 1, index, d2) == 1 && d2[0] < 1.0f) near.push_back(std::sqrt(d2[0]));
  Agreement g;
  if (near.empty()) return g;
  std::nth_element(near.begin(), near.begin() + near.size() / 2, near.end());
  g.median = near[near.size() / 2];
  g.overlap = static_cast<double>(near.size()) / b->size();
  return g;
}

// Where the merged map puts drive 1's first scan relative to drive 0's, against the truth.
double placementError(const std::vector<Eigen::Isometry3d>& poses) {
  const Eigen::Isometry3d estimate = poses[0].inverse() * poses[kScans];
  return (estimate.translation() - trueDrive1InDrive0().translation()).norm();
}

// ATE of both drives at once (SE(3)-aligned) against the simulator's world poses: a drive placed
// wrongly beside the other shows here even when each drive alone is right.
double jointAte(const std::vector<Eigen::Isometry3d>& poses) {
  std::vector<Eigen::Isometry3d> truth = barymap::sim::simulatedTrajectory(driveOptions(0));
  const std::vector<Eigen::Isometry3d> second = barymap::sim::simulatedTrajectory(driveOptions(1));
  truth.insert(truth.end(), second.begin(), second.end());
  return barymap::backend::absoluteTrajectoryError(poses, truth).rmse;
}

std::vector<Eigen::Isometry3d> mergedPoses(const fs::path& out) {
  return barymap::io::readTrajectory((out / "poses_kitti.txt").string()).T_world_pose;
}

// Each drive's fragments carry its GNSS fixes (0.5 m, 1 m): the merge places both in ENU, finds
// the loops between them, and the two drives' maps agree to centimetres where they overlap.
TEST(MultiDrive, TwoDrivesOfOneTownWithGnssMergeIntoOneMapWhoseDrivesAgree) {
  const Town town("barymap_multi_drive_gnss");
  for (int d = 0; d < 2; ++d) town.makeFragments(d, true);
  const fs::path out = town.dir / "merged";
  ASSERT_EQ(town.merge(town.fragment(0, 0, true).string() + " " + town.fragment(1, 1, true).string() + " " +
                           town.fragment(0, 1, true).string() + " " + town.fragment(1, 0, true).string(),
                       out),
            0)
      << slurp(out.string() + ".log");
  const YAML::Node report = YAML::LoadFile((out / "report.json").string());
  EXPECT_EQ(report["status"].as<std::string>(), "ok");
  EXPECT_EQ(report["scans"].as<int>(), 2 * kScans);
  ASSERT_EQ(report["drives"].size(), 2u);
  for (int d = 0; d < 2; ++d) {
    EXPECT_EQ(report["drives"][d]["placed_by"].as<std::string>(), "gnss");
    EXPECT_EQ(report["drives"][d]["first_scan"].as<int>(), d * kScans);
    EXPECT_GE(report["drives"][d]["loops_to_other_drives"].as<int>(), 5);
  }
  EXPECT_TRUE(fs::exists(out / "georef.yaml"));
  const std::vector<Eigen::Isometry3d> poses = mergedPoses(out);
  ASSERT_EQ(poses.size(), static_cast<size_t>(2 * kScans));
  // Both drives against the truth at once: the fixes (0.5 m) place the drives, the odometry and
  // the loops keep their shape (one drive mapped alone, with its fixes or without: 0.026 m /
  // 0.013 m; 0.23 m with the fixes when the edges were weighed by the fitness alone).
  const double ate = jointAte(poses);
  const Agreement g = agreement(town, poses);
  std::printf(
      "two drives placed by GNSS: joint ATE %.4f m, map-to-map median %.4f m over %.0f %% of drive 1's points\n", ate,
      g.median, 100 * g.overlap);
  EXPECT_LT(ate, 0.05);
  EXPECT_LT(g.median, 0.1);
  EXPECT_GT(g.overlap, 0.5);
  EXPECT_EQ(slurp(out.string() + ".log").find("shares no loop"), std::string::npos);
}

// Without GNSS, drive 1 is placed by a transform 1 m and 4 degrees off the truth; the loops
// between the drives correct it. Every way the placement can be missing or wrong is refused.
TEST(MultiDrive, WithoutGnssAGivenTransformPlacesTheDriveAndTheLoopsCorrectIt) {
  const Town town("barymap_multi_drive_transform");
  for (int d = 0; d < 2; ++d) town.makeFragments(d, false);
  const std::string both = town.fragment(0, 0, false).string() + " " + town.fragment(0, 1, false).string() + " " +
                           town.fragment(1, 0, false).string() + " " + town.fragment(1, 1, false).string();
  const Eigen::Isometry3d truth = trueDrive1InDrive0();
  const Eigen::Vector3d t = truth.translation() + Eigen::Vector3d(0.8, -0.6, 0.0);
  const Eigen::Vector3d ypr = truth.linear().eulerAngles(2, 1, 0) * 180.0 / M_PI;
  char transform[256];
  std::snprintf(transform, sizeof transform, " --transform %s=%.4f,%.4f,%.4f,%.4f,%.4f,%.4f",
                town.fragment(1, 1, false).c_str(), t.x(), t.y(), t.z(), ypr[2], ypr[1], ypr[0] + 4.0);
  const fs::path out = town.dir / "merged";
  ASSERT_EQ(town.merge(both + transform, out), 0) << slurp(out.string() + ".log");
  const YAML::Node report = YAML::LoadFile((out / "report.json").string());
  EXPECT_EQ(report["drives"][1]["placed_by"].as<std::string>(), "transform");
  EXPECT_GE(report["drives"][1]["loops_to_other_drives"].as<int>(), 5);
  EXPECT_FALSE(fs::exists(out / "georef.yaml"));
  const std::vector<Eigen::Isometry3d> poses = mergedPoses(out);
  ASSERT_EQ(poses.size(), static_cast<size_t>(2 * kScans));
  EXPECT_LT(poses[0].translation().norm(), 1e-9);  // the map's frame is drive 0's first scan
  EXPECT_LT(placementError(poses), 0.1);
  const double ate = jointAte(poses);
  EXPECT_LT(ate, 0.05);
  const Agreement g = agreement(town, poses);
  std::printf(
      "two drives placed by a transform 1 m / 4 deg off: joint ATE %.4f m, map-to-map median %.4f m over %.0f %%\n",
      ate, g.median, 100 * g.overlap);
  EXPECT_LT(g.median, 0.1);

  // Nothing places drive 2: a usage error naming it.
  EXPECT_EQ(town.merge(both, town.dir / "no_placement"), 2);
  EXPECT_NE(slurp((town.dir / "no_placement").string() + ".log").find("has no GNSS fixes and no --transform"),
            std::string::npos)
      << slurp((town.dir / "no_placement").string() + ".log");
  // --gnss is one drive's file.
  EXPECT_EQ(town.merge(both + " --gnss " + (town.seq(0) / "gnss.csv").string(), town.dir / "one_file"), 2);
  EXPECT_NE(slurp((town.dir / "one_file").string() + ".log").find("give each drive its fixes with map-chunk --gnss"),
            std::string::npos);
  // A transform for a fragment that is not given.
  EXPECT_EQ(town.merge(both + " --transform /nowhere=0,0,0,0,0,0", town.dir / "unknown"), 2);
  EXPECT_NE(slurp((town.dir / "unknown").string() + ".log").find("which is not a fragment given"), std::string::npos);
  EXPECT_EQ(town.merge(both + " --transform " + town.fragment(1, 0, false).string() + "=1,2,3", town.dir / "short"), 2);
  EXPECT_NE(slurp((town.dir / "short").string() + ".log").find("(3 numbers)"), std::string::npos);
  // One drive with GNSS, the other without: the other is named.
  town.makeFragments(0, true);
  EXPECT_EQ(town.merge(town.fragment(0, 0, true).string() + " " + town.fragment(0, 1, true).string() + " " +
                           town.fragment(1, 0, false).string() + " " + town.fragment(1, 1, false).string(),
                       town.dir / "mixed"),
            1);
  EXPECT_NE(slurp((town.dir / "mixed").string() + ".log").find("carries no GNSS fixes"), std::string::npos)
      << slurp((town.dir / "mixed").string() + ".log");
}

}  // namespace
