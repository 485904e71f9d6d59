// Back end: outlier rejection on generated graphs with injected false loops, and on clean ones.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <gtest/gtest.h>

#include <set>

namespace barymap::backend {
namespace {

sim::SimulatedPoseGraph noisyGraph(std::uint32_t seed) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 1500;
  o.sigma_rotation = 0.005;
  o.sigma_translation = 0.03;
  o.seed = seed;
  return sim::simulatePoseGraph(o);
}

TEST(Outliers, CleanGraphKeepsEveryEdge) {
  for (std::uint32_t seed : {1u, 2u}) {
    const auto s = noisyGraph(seed);
    const OutlierReport r = findOutlierEdges(s.graph);
    EXPECT_LE(r.rejected, s.graph.numEdges() / 200) << "seed " << seed;  // at most 0.5 %
  }
}

class FalseLoops : public ::testing::TestWithParam<double> {};

TEST_P(FalseLoops, MostFalseLoopsGoAndFewTrueEdges) {
  const auto s = noisyGraph(7);
  std::vector<int> false_edges;
  const PoseGraph g = sim::injectFalseLoops(s.graph, GetParam(), 11, false_edges);
  ASSERT_GT(false_edges.size(), 10u);
  const std::set<int> is_false(false_edges.begin(), false_edges.end());
  const OutlierReport r = findOutlierEdges(g);
  int false_dropped = 0, true_dropped = 0;
  for (int e = 0; e < g.numEdges(); ++e)
    if (r.verdicts[e].rejected) {
      (is_false.count(e) ? false_dropped : true_dropped)++;
      EXPECT_FALSE(r.verdicts[e].reason.empty());
    }
  EXPECT_GE(false_dropped, 0.9 * false_edges.size()) << GetParam();
  EXPECT_LE(true_dropped, 0.02 * (g.numEdges() - false_edges.size())) << GetParam();
  // The solve without the rejected edges is far better than with every edge.
  const double with_all = absoluteTrajectoryError(solve(g).T_world_node, s.truth).rmse;
  const double filtered = absoluteTrajectoryError(solve(withoutRejectedEdges(g, r)).T_world_node, s.truth).rmse;
  EXPECT_LT(filtered, 0.5 * with_all) << filtered << " vs " << with_all;
}

INSTANTIATE_TEST_SUITE_P(Ratios, FalseLoops, ::testing::Values(0.05, 0.15, 0.30));

}  // namespace
}  // namespace barymap::backend
