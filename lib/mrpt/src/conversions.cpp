// MRPT interop: poses, information matrices and pose graphs.
#include <barymap/mrpt/conversions.hpp>

#include <barymap/backend/se3.hpp>

#include <mrpt/math/CMatrixFixed.h>

#include <cmath>
#include <stdexcept>

namespace barymap::mrpt {

using namespace barymap::backend;

::mrpt::poses::CPose3D toMrpt(const Eigen::Isometry3d& T) {
  ::mrpt::math::CMatrixDouble44 m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = T.matrix()(r, c);
  return ::mrpt::poses::CPose3D(m);
}

Eigen::Isometry3d fromMrpt(const ::mrpt::poses::CPose3D& pose) {
  ::mrpt::math::CMatrixDouble44 m;
  pose.getHomogeneousMatrix(m);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m(r, c);
  return T;
}

namespace {

// MRPT's 6-vector of a pose: x y z and the yaw-pitch-roll of R = Rz(yaw) Ry(pitch) Rx(roll).
Vector6d mrptCoordinates(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d& R = T.linear();
  Vector6d v;
  v.head<3>() = T.translation();
  v[3] = std::atan2(R(1, 0), R(0, 0));
  v[4] = std::atan2(-R(2, 0), std::hypot(R(0, 0), R(1, 0)));
  v[5] = std::atan2(R(2, 1), R(2, 2));
  return v;
}

// d mrptCoordinates(Z Exp(xi)) / d xi at xi = 0, by central differences (angles unwrapped).
Matrix6d jacobian(const Eigen::Isometry3d& Z) {
  constexpr double h = 1e-6;
  Matrix6d J;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d[k] = h;
    Vector6d diff = mrptCoordinates(Z * expSE3(d)) - mrptCoordinates(Z * expSE3(-d));
    for (int a = 3; a < 6; ++a) diff[a] = std::remainder(diff[a], 2 * M_PI);
    J.col(k) = diff / (2 * h);
  }
  return J;
}

}  // namespace

Matrix6d informationToMrpt(const Matrix6d& information, const Eigen::Isometry3d& Z) {
  // v - v(Z) = J xi, so info_v = J^-T info_xi J^-1.
  const Matrix6d Jinv = jacobian(Z).inverse();
  const Matrix6d out = Jinv.transpose() * information * Jinv;
  return 0.5 * (out + out.transpose());
}

Matrix6d informationFromMrpt(const Matrix6d& mrpt_information, const Eigen::Isometry3d& Z) {
  const Matrix6d J = jacobian(Z);
  const Matrix6d out = J.transpose() * mrpt_information * J;
  return 0.5 * (out + out.transpose());
}

::mrpt::graphs::CNetworkOfPoses3DInf toMrpt(const PoseGraph& graph) {
  ::mrpt::graphs::CNetworkOfPoses3DInf out;
  for (const Node& n : graph.nodes()) {
    if (n.id < 0) throw std::invalid_argument("MRPT node ids are unsigned: barymap id " + std::to_string(n.id));
    out.nodes[static_cast<::mrpt::graphs::TNodeID>(n.id)] = toMrpt(n.T_world_node);
  }
  if (!graph.nodes().empty()) out.root = static_cast<::mrpt::graphs::TNodeID>(graph.nodes().front().id);
  for (const Edge& e : graph.edges()) {
    ::mrpt::poses::CPose3DPDFGaussianInf pdf;
    pdf.mean = toMrpt(e.T_from_to);
    const Matrix6d info = informationToMrpt(e.information, e.T_from_to);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) pdf.cov_inv(r, c) = info(r, c);
    out.insertEdge(static_cast<::mrpt::graphs::TNodeID>(graph.nodes()[e.from].id),
                   static_cast<::mrpt::graphs::TNodeID>(graph.nodes()[e.to].id), pdf);
  }
  return out;
}

namespace {
template <class Network, class EdgeInformation>
PoseGraph fromNetwork(const Network& graph, EdgeInformation information) {
  PoseGraph out;
  // The root first: barymap anchors its first node.
  if (graph.nodes.count(graph.root))
    out.addNode(static_cast<std::int64_t>(graph.root), fromMrpt(graph.nodes.at(graph.root)));
  for (const auto& [id, pose] : graph.nodes)
    if (id != graph.root) out.addNode(static_cast<std::int64_t>(id), fromMrpt(pose));
  for (const auto& [ids, edge] : graph.edges) {
    if (!out.hasId(static_cast<std::int64_t>(ids.first)) || !out.hasId(static_cast<std::int64_t>(ids.second)))
      throw std::invalid_argument("MRPT graph: edge " + std::to_string(ids.first) + " -> " +
                                  std::to_string(ids.second) + " names a node the graph does not have");
    out.addEdge(static_cast<std::int64_t>(ids.first), static_cast<std::int64_t>(ids.second), information(edge).first,
                information(edge).second);
  }
  return out;
}
}  // namespace

PoseGraph fromMrpt(const ::mrpt::graphs::CNetworkOfPoses3DInf& graph) {
  return fromNetwork(graph, [](const ::mrpt::poses::CPose3DPDFGaussianInf& pdf) {
    const Eigen::Isometry3d Z = fromMrpt(pdf.mean);
    Matrix6d info;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) info(r, c) = pdf.cov_inv(r, c);
    return std::make_pair(Z, informationFromMrpt(info, Z));
  });
}

PoseGraph fromMrpt(const ::mrpt::graphs::CNetworkOfPoses3D& graph) {
  return fromNetwork(graph, [](const ::mrpt::poses::CPose3D& pose) {
    return std::make_pair(fromMrpt(pose), Matrix6d(Matrix6d::Identity()));
  });
}

}  // namespace barymap::mrpt
