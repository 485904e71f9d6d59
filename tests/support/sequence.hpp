// Tests: a simulated sequence on disk (scans and times.txt, as `barymap simulate` writes them)
// and how far two runs' poses are apart.
#pragma once

#include <barymap/backend/metrics.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <vector>

namespace barymap::test {

using namespace barymap::backend;

struct SequenceFiles {
  std::vector<std::filesystem::path> scans;  // sorted by name
  std::vector<double> times;                 // times.txt, one per scan
};

inline SequenceFiles sequenceFiles(const std::filesystem::path& seq) {
  SequenceFiles s;
  std::ifstream times(seq / "times.txt");
  for (double t; times >> t;) s.times.push_back(t);
  for (const auto& e : std::filesystem::directory_iterator(seq / "scans")) s.scans.push_back(e.path());
  std::sort(s.scans.begin(), s.scans.end());
  return s;
}

// The largest position difference between two pose files of the same scans (no alignment).
inline double maxPoseDifference(const std::filesystem::path& a, const std::filesystem::path& b) {
  const auto pa = io::readTrajectory(a.string()), pb = io::readTrajectory(b.string());
  EXPECT_EQ(pa.T_world_pose.size(), pb.T_world_pose.size());
  if (pa.T_world_pose.size() != pb.T_world_pose.size() || pa.T_world_pose.empty()) return 1e9;
  return absoluteTrajectoryError(pa.T_world_pose, pb.T_world_pose, false).max;
}

}  // namespace barymap::test
