// I/O: TUM and KITTI trajectories and their matching.
#include <barymap/backend/se3.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../support/scratch.hpp"

namespace barymap::io {

using namespace barymap::backend;
namespace {

namespace fs = std::filesystem;

TEST(TrajectoryIo, KittiAndTumRoundTripAndMatchByStampAndOrder) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_traj";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<Eigen::Isometry3d> poses;
  std::vector<double> stamps;
  for (int k = 0; k < 20; ++k) {
    poses.push_back(
        makeIsometry(expSO3(Eigen::Vector3d(0.01 * k, -0.02 * k, 0.3 * k)), Eigen::Vector3d(k, 2 * k, -0.5 * k)));
    stamps.push_back(1700000000.123456 + 0.1 * k);
  }
  writeTrajectoryKitti((dir / "p.txt").string(), poses);
  writeTrajectoryTum((dir / "p.tum").string(), stamps, poses);
  const Trajectory kitti = readTrajectory((dir / "p.txt").string());
  const Trajectory tum = readTrajectory((dir / "p.tum").string());
  EXPECT_EQ(kitti.format, TrajectoryFormat::Kitti);
  EXPECT_EQ(tum.format, TrajectoryFormat::Tum);
  ASSERT_EQ(kitti.T_world_pose.size(), poses.size());
  ASSERT_EQ(tum.T_world_pose.size(), poses.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    EXPECT_LT((kitti.T_world_pose[k].matrix() - poses[k].matrix()).norm(), 1e-12);
    EXPECT_LT((tum.T_world_pose[k].matrix() - poses[k].matrix()).norm(), 1e-12);
    EXPECT_DOUBLE_EQ(tum.stamps[k], stamps[k]);
  }
  std::vector<Eigen::Isometry3d> a, b;
  matchTrajectories(tum, tum, a, b);
  EXPECT_EQ(a.size(), poses.size());
  matchTrajectories(kitti, tum, a, b);  // mixed formats: by order
  EXPECT_EQ(a.size(), poses.size());
  std::ofstream(dir / "bad.txt") << "1 2 3\n";
  try {
    readTrajectory((dir / "bad.txt").string());
    FAIL() << "expected a ParseError";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:1:"), std::string::npos);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace barymap::io
