// I/O: trajectories (pose lists) in g2o vertices, TUM and KITTI formats.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace barymap::io {

enum class TrajectoryFormat { G2oVertices, Tum, Kitti };

struct Trajectory {
  TrajectoryFormat format = TrajectoryFormat::Kitti;
  std::vector<std::int64_t> ids;  // vertex ids (g2o) or line order (TUM, KITTI)
  std::vector<double> stamps;     // TUM timestamps, else empty
  std::vector<Eigen::Isometry3d> T_world_pose;
};

// Reads a pose file, recognising the format by its content: VERTEX records (g2o or TORO), 8
// numbers a line (TUM: t x y z qx qy qz qw) or 12 (KITTI: 3x4 row-major). Errors name file and line.
Trajectory readTrajectory(const std::string& path);

// Writes atomically, 17 significant digits.
void writeTrajectoryKitti(const std::string& path, const std::vector<Eigen::Isometry3d>& poses);
void writeTrajectoryTum(const std::string& path, const std::vector<double>& stamps,
                        const std::vector<Eigen::Isometry3d>& poses);

// Pairs up two trajectories for comparison: by vertex id when both are g2o, by timestamp when both
// are TUM, otherwise by order (which then must have equal lengths). Throws when nothing matches.
void matchTrajectories(const Trajectory& a, const Trajectory& b, std::vector<Eigen::Isometry3d>& matched_a,
                       std::vector<Eigen::Isometry3d>& matched_b);

}  // namespace barymap::io
