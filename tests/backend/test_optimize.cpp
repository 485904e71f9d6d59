// Back end: optimize(), the one entry point of `barymap optimize` and `barymap map`, and the
// factorisation choice (SolveOptions::linear_solver) through every mode.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/optimize.hpp>
#include <barymap/sim/gnss_drive_sim.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <gtest/gtest.h>

#include <set>
#include <utility>

namespace barymap::backend {
namespace {

sim::SimulatedPoseGraph noisyGraph(std::uint32_t seed) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 800;
  o.sigma_rotation = 0.003;
  o.sigma_translation = 0.02;
  o.seed = seed;
  return sim::simulatePoseGraph(o);
}

double maxPositionGap(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  double gap = 0.0;
  for (size_t k = 0; k < a.size(); ++k) gap = std::max(gap, (a[k].translation() - b[k].translation()).norm());
  return gap;
}

// The two factorisations solve the same systems: every mode gives the same poses (to rounding; the
// paper mode's one-shot system is the worst conditioned) and the same objective.
TEST(Optimize, BlockCholeskyAndCholmodGiveTheSameSolutionInEveryMode) {
  const auto s = noisyGraph(3);
  struct Case {
    Mode mode;
    int refine;
    double tolerance;  // metres
  };
  for (const Case c : {Case{Mode::Linear, 0, 1e-9}, Case{Mode::Linear, 3, 1e-9}, Case{Mode::Paper, 0, 1e-5}}) {
    SolveOptions block, cholmod;
    block.mode = cholmod.mode = c.mode;
    block.refine_iterations = cholmod.refine_iterations = c.refine;
    block.linear_solver = LinearSolverType::BlockCholesky;
    cholmod.linear_solver = LinearSolverType::Cholmod;
    const SolveResult a = solve(s.graph, block), b = solve(s.graph, cholmod);
    ASSERT_EQ(a.status, SolveStatus::Ok) << a.message;
    ASSERT_EQ(b.status, SolveStatus::Ok) << b.message;
    EXPECT_LT(maxPositionGap(a.T_world_node, b.T_world_node), c.tolerance)
        << toString(c.mode) << " refine " << c.refine;
    EXPECT_NEAR(a.objective_final, b.objective_final, 1e-6 * a.objective_final) << toString(c.mode);
    // And both are the solution, not just equal: far below dead reckoning in the default mode.
    if (c.mode == Mode::Linear) {
      EXPECT_LT(absoluteTrajectoryError(a.T_world_node, s.truth).rmse,
                0.2 * absoluteTrajectoryError(s.graph.poses(), s.truth).rmse);
    }
  }
}

TEST(Optimize, GnssFixesWithCholmodMatchTheBlockCholesky) {
  sim::GnssDriveOptions o;
  o.seed = 4;
  const sim::GnssDrive d = sim::simulateGnssDrive(o);
  OptimizeOptions block, cholmod;
  block.solve.linear_solver = LinearSolverType::BlockCholesky;
  cholmod.solve.linear_solver = LinearSolverType::Cholmod;
  const OptimizeResult a = optimize(d.graph, d.fixes, block), b = optimize(d.graph, d.fixes, cholmod);
  ASSERT_TRUE(a.gnss_used && b.gnss_used);
  EXPECT_LT(maxPositionGap(a.solve.T_world_node, b.solve.T_world_node), 1e-6);
  EXPECT_LT(absoluteTrajectoryError(a.solve.T_world_node, d.truth_enu, false).rmse, 1.1);
}

// The same as the parts called one after the other: rejection, then the solve of what is left.
TEST(Optimize, RejectsFalseLoopsThenSolvesWhatIsLeft) {
  const auto s = noisyGraph(7);
  std::vector<int> false_edges;
  const PoseGraph g = sim::injectFalseLoops(s.graph, 0.1, 5, false_edges);
  ASSERT_GT(false_edges.size(), 10u);
  OptimizeOptions options;
  options.reject_outliers = true;
  const OptimizeResult r = optimize(g, {}, options);
  ASSERT_EQ(r.solve.status, SolveStatus::Ok) << r.solve.message;
  EXPECT_FALSE(r.gnss_used);
  const OutlierReport expected = findOutlierEdges(g);
  ASSERT_EQ(r.outliers.verdicts.size(), expected.verdicts.size());
  EXPECT_EQ(r.outliers.rejected, expected.rejected);
  EXPECT_EQ(r.graph.numEdges(), g.numEdges() - expected.rejected);
  EXPECT_EQ(r.graph.numNodes(), g.numNodes());
  const SolveResult direct = solve(withoutRejectedEdges(g, expected));
  EXPECT_EQ(maxPositionGap(r.solve.T_world_node, direct.T_world_node), 0.0);
  int false_dropped = 0;
  for (int e : false_edges) false_dropped += r.outliers.verdicts[e].rejected;
  EXPECT_GE(false_dropped, static_cast<int>(0.9 * false_edges.size()));
  // With the false loops left in, the map is bent; with rejection it is as good as clean.
  const double clean = absoluteTrajectoryError(solve(s.graph).T_world_node, s.truth).rmse;
  EXPECT_LT(absoluteTrajectoryError(r.solve.T_world_node, s.truth).rmse, 1.1 * clean);
}

// A graph moved in (barymap optimize does, without rejection) solves as a copied one, rejection
// or not.
TEST(Optimize, AGraphMovedInSolvesAsACopiedOne) {
  const auto s = noisyGraph(7);
  std::vector<int> false_edges;
  const PoseGraph g = sim::injectFalseLoops(s.graph, 0.1, 5, false_edges);
  for (const bool reject : {false, true}) {
    OptimizeOptions options;
    options.reject_outliers = reject;
    const OptimizeResult copied = optimize(g, {}, options);
    PoseGraph given = g;
    const OptimizeResult moved = optimize(std::move(given), {}, options);
    ASSERT_EQ(moved.solve.status, SolveStatus::Ok) << moved.solve.message;
    EXPECT_EQ(moved.outliers.rejected, copied.outliers.rejected);
    EXPECT_EQ(moved.graph.numEdges(), g.numEdges() - (reject ? copied.outliers.rejected : 0));
    EXPECT_EQ(moved.graph.numNodes(), g.numNodes());
    EXPECT_EQ(maxPositionGap(moved.solve.T_world_node, copied.solve.T_world_node), 0.0);
  }
}

TEST(Optimize, TooFewFixesSolveWithoutGnssAndSaySo) {
  sim::GnssDriveOptions o;
  o.length = 200;
  const sim::GnssDrive d = sim::simulateGnssDrive(o);
  const std::vector<GnssFix> two(d.fixes.begin(), d.fixes.begin() + 2);
  const OptimizeResult r = optimize(d.graph, two);
  ASSERT_EQ(r.solve.status, SolveStatus::Ok) << r.solve.message;
  EXPECT_FALSE(r.gnss_used);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("only 2 usable GNSS fixes"), std::string::npos) << r.warnings[0];
  // The plain solve: the anchor keeps its input pose (not ENU).
  EXPECT_TRUE(r.solve.T_world_node[0].isApprox(d.graph.nodes()[0].T_world_node, 1e-12));
  EXPECT_TRUE(optimize(d.graph, {}).warnings.empty());
}

}  // namespace
}  // namespace barymap::backend

namespace barymap::backend {
namespace {

// Issue 12, case 8: one information entry of 1e12 on a loop edge, the input at the optimum. The
// linear mode's one isotropic weight per edge makes its result far worse than that input; the
// solve must not hand it back, and refinement from there keeps the optimum.
TEST(Optimize, ExtremeInformationNeverMakesTheLinearResultWorseThanItsInput) {
  auto s = noisyGraph(11);
  PoseGraph g;
  for (const Node& n : s.graph.nodes()) g.addNode(n.id, n.T_world_node);
  bool bent = false;
  for (const Edge& e : s.graph.edges()) {
    Matrix6d info = e.information;
    if (!bent && e.to - e.from > 1) info(0, 0) = 1e12, bent = true;
    g.addEdge(s.graph.nodes()[e.from].id, s.graph.nodes()[e.to].id, e.T_from_to, info, e.kind);
  }
  SolveOptions refine;
  refine.refine_iterations = 20;
  const SolveResult optimum = solve(g, refine);
  ASSERT_NE(optimum.status, SolveStatus::Failed) << optimum.message;
  g.setPoses(optimum.T_world_node);
  const SolveResult r = solve(g);
  ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
  EXPECT_GT(r.objective_linear, 10.0 * r.objective_initial) << "the case must bite";
  EXPECT_LE(r.objective_final, r.objective_initial);
  EXPECT_NE(r.message.find("input poses are kept"), std::string::npos) << r.message;
  for (int i = 0; i < g.numNodes(); ++i) EXPECT_TRUE(r.T_world_node[i].isApprox(g.nodes()[i].T_world_node, 1e-9)) << i;
  const SolveResult refined = solve(g, refine);
  EXPECT_LE(refined.objective_final, r.objective_initial * (1 + 1e-9));
  // The paper mode is reported as published, whatever it gives.
  SolveOptions paper;
  paper.mode = Mode::Paper;
  EXPECT_EQ(solve(g, paper).message.find("input poses are kept"), std::string::npos);
}

TEST(Optimize, ATranslationBeyondAMillionKilometresIsRefusedByTheGraph) {
  PoseGraph g;
  g.addNode(0, Eigen::Isometry3d::Identity());
  g.addNode(1, Eigen::Isometry3d::Identity());
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation().x() = 1e154;
  try {
    g.addEdge(0, 1, far, Matrix6d::Identity());
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at most 1e+09 m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(g.addNode(2, far), std::invalid_argument);
}

}  // namespace
}  // namespace barymap::backend
