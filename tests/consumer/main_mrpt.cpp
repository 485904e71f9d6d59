// A downstream MRPT program: hands a square loop as an mrpt::graphs::CNetworkOfPoses3DInf to
// barymap's linear back end. Exit code 0 only when the poses are recovered.
#include <barymap/backend/solve.hpp>
#include <barymap/mrpt/conversions.hpp>

#include <cmath>
#include <cstdio>

int main() {
  mrpt::graphs::CNetworkOfPoses3DInf graph;
  for (int k = 0; k < 4; ++k) graph.nodes[k] = mrpt::poses::CPose3D();  // unknown: all at the origin
  for (int k = 0; k < 4; ++k) {
    mrpt::poses::CPose3DPDFGaussianInf edge;
    edge.mean = mrpt::poses::CPose3D(1.0, 0, 0, M_PI / 2, 0, 0);  // 1 m ahead, then a left turn
    edge.cov_inv.setIdentity();
    graph.insertEdge(k, (k + 1) % 4, edge);
  }
  graph.root = 0;
  const barymap::backend::PoseGraph ours = barymap::mrpt::fromMrpt(graph);
  const barymap::backend::SolveResult result = barymap::backend::solve(ours);
  const double want[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    const auto p = barymap::mrpt::toMrpt(result.T_world_node[ours.indexOf(k)]);
    worst = std::max(worst, std::hypot(p.x() - want[k][0], p.y() - want[k][1]));
  }
  std::printf("worst position error %.3g m\n", worst);
  return result.status == barymap::backend::SolveStatus::Ok && worst < 1e-6 ? 0 : 1;
}
