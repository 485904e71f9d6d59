// I/O: trajectories in g2o vertex, TUM and KITTI formats.
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <barymap/backend/se3.hpp>

#include "text_parse.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

namespace barymap::io {

using namespace barymap::backend;

using detail::Location;

Trajectory readTrajectory(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw detail::cannotOpen("pose", path);
  Trajectory traj;
  std::vector<std::string> warnings;
  std::string line;
  Location where{path, 0};
  bool decided = false;
  while (std::getline(in, line)) {
    ++where.line;
    const auto tok = detail::tokenize(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    if (tok[0].rfind("EDGE", 0) == 0 || tok[0] == "FIX") continue;  // a whole graph file
    if (!decided) {
      if (tok[0] == "VERTEX_SE3:QUAT" || tok[0] == "VERTEX3")
        traj.format = TrajectoryFormat::G2oVertices;
      else if (tok.size() == 8)
        traj.format = TrajectoryFormat::Tum;
      else if (tok.size() == 12)
        traj.format = TrajectoryFormat::Kitti;
      else
        throw ParseError(where.prefix() +
                         "not a pose line: expected VERTEX records, 8 numbers (TUM) "
                         "or 12 numbers (KITTI), found " +
                         std::to_string(tok.size()) + " fields");
      decided = true;
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    if (traj.format == TrajectoryFormat::G2oVertices) {
      if (tok[0] == "VERTEX_SE3:QUAT") {
        detail::expectFields(tok, 8, where);
        double v[7];
        for (int k = 0; k < 7; ++k) v[k] = detail::toDouble(tok[2 + k], where, "a pose value");
        T = makeIsometry(detail::rotationFromQuaternion(v[3], v[4], v[5], v[6], where, warnings),
                         Eigen::Vector3d(v[0], v[1], v[2]));
      } else if (tok[0] == "VERTEX3") {
        detail::expectFields(tok, 7, where);
        double v[6];
        for (int k = 0; k < 6; ++k) v[k] = detail::toDouble(tok[2 + k], where, "a pose value");
        T = makeIsometry(rotationFromRollPitchYaw(v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
      } else {
        throw ParseError(where.prefix() + "unexpected record '" + std::string(tok[0]) + "' in a vertex file");
      }
      traj.ids.push_back(detail::toInt(tok[1], where, "the vertex id"));
    } else if (traj.format == TrajectoryFormat::Tum) {
      if (tok.size() != 8)
        throw ParseError(where.prefix() + "TUM line needs 8 numbers, found " + std::to_string(tok.size()));
      double v[8];
      for (int k = 0; k < 8; ++k) v[k] = detail::toDouble(tok[k], where, "a TUM value");
      T = makeIsometry(detail::rotationFromQuaternion(v[4], v[5], v[6], v[7], where, warnings),
                       Eigen::Vector3d(v[1], v[2], v[3]));
      traj.stamps.push_back(v[0]);
      traj.ids.push_back(static_cast<std::int64_t>(traj.ids.size()));
    } else {
      if (tok.size() != 12)
        throw ParseError(where.prefix() + "KITTI line needs 12 numbers, found " + std::to_string(tok.size()));
      Eigen::Matrix<double, 3, 4> M;
      for (int k = 0; k < 12; ++k) M(k / 4, k % 4) = detail::toDouble(tok[k], where, "a KITTI value");
      const Eigen::Matrix3d R = M.leftCols<3>();
      if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0)
        throw ParseError(where.prefix() + "the 3x3 block is not a rotation");
      Eigen::Quaterniond q(R);
      T = makeIsometry(q.normalized().toRotationMatrix(), M.col(3));
      traj.ids.push_back(static_cast<std::int64_t>(traj.ids.size()));
    }
    traj.T_world_pose.push_back(T);
  }
  if (traj.T_world_pose.empty()) throw ParseError(path + ": no poses found");
  return traj;
}

namespace {
void writeRow(std::ostream& os, const std::vector<double>& values) {
  char buf[32];
  for (size_t k = 0; k < values.size(); ++k) {
    std::snprintf(buf, sizeof buf, k ? " %.17g" : "%.17g", values[k]);
    os << buf;
  }
  os << '\n';
}
}  // namespace

void writeTrajectoryKitti(const std::string& path, const std::vector<Eigen::Isometry3d>& poses) {
  writeFileAtomically(path, [&](std::ostream& os) {
    for (const Eigen::Isometry3d& T : poses) {
      const Eigen::Matrix<double, 3, 4> M = T.matrix().topRows<3>();
      std::vector<double> v;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) v.push_back(M(r, c));
      writeRow(os, v);
    }
  });
}

void writeTrajectoryTum(const std::string& path, const std::vector<double>& stamps,
                        const std::vector<Eigen::Isometry3d>& poses) {
  if (stamps.size() != poses.size()) throw std::invalid_argument("TUM: one stamp per pose expected");
  writeFileAtomically(path, [&](std::ostream& os) {
    for (size_t k = 0; k < poses.size(); ++k) {
      const Eigen::Vector3d t = poses[k].translation();
      const Eigen::Quaterniond q(poses[k].linear());
      writeRow(os, {stamps[k], t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()});
    }
  });
}

void matchTrajectories(const Trajectory& a, const Trajectory& b, std::vector<Eigen::Isometry3d>& matched_a,
                       std::vector<Eigen::Isometry3d>& matched_b) {
  matched_a.clear();
  matched_b.clear();
  if (a.format == TrajectoryFormat::G2oVertices && b.format == TrajectoryFormat::G2oVertices) {
    std::map<std::int64_t, size_t> index_b;
    for (size_t k = 0; k < b.ids.size(); ++k) index_b[b.ids[k]] = k;
    for (size_t k = 0; k < a.ids.size(); ++k) {
      const auto it = index_b.find(a.ids[k]);
      if (it == index_b.end()) continue;
      matched_a.push_back(a.T_world_pose[k]);
      matched_b.push_back(b.T_world_pose[it->second]);
    }
  } else if (a.format == TrajectoryFormat::Tum && b.format == TrajectoryFormat::Tum) {
    // Nearest stamp within 10 ms.
    std::vector<size_t> order(b.stamps.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return b.stamps[x] < b.stamps[y]; });
    for (size_t k = 0; k < a.stamps.size(); ++k) {
      const auto it = std::lower_bound(order.begin(), order.end(), a.stamps[k],
                                       [&](size_t idx, double s) { return b.stamps[idx] < s; });
      double best = 1e-2;
      size_t pick = order.size();
      for (auto c : {it, it == order.begin() ? it : it - 1}) {
        if (c == order.end()) continue;
        const double d = std::abs(b.stamps[*c] - a.stamps[k]);
        if (d <= best) best = d, pick = *c;
      }
      if (pick == order.size()) continue;
      matched_a.push_back(a.T_world_pose[k]);
      matched_b.push_back(b.T_world_pose[pick]);
    }
  } else {
    if (a.T_world_pose.size() != b.T_world_pose.size())
      throw std::runtime_error(
          "the poses cannot be matched: the first file has " + std::to_string(a.T_world_pose.size()) +
          " poses, the second " + std::to_string(b.T_world_pose.size()) +
          ", and without vertex ids (both g2o) or stamps (both TUM) poses are matched line by line, "
          "which needs equal lengths; give both files ids or stamps");
    matched_a = a.T_world_pose;
    matched_b = b.T_world_pose;
  }
  if (matched_a.empty()) throw std::runtime_error("no poses of the two files match");
}

}  // namespace barymap::io
