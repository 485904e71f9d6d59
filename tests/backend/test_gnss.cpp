// Back end: GNSS fusion on simulated drives against the ENU truth (no alignment).
#include <barymap/backend/gnss.hpp>
#include <barymap/backend/metrics.hpp>
#include <barymap/sim/gnss_drive_sim.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace barymap::backend {
namespace {

TEST(Gnss, FusedErrorFarBelowBothOdometryAndFixes) {
  for (std::uint32_t seed : {3u, 4u}) {
    sim::GnssDriveOptions o;
    o.seed = seed;
    const sim::GnssDrive d = sim::simulateGnssDrive(o);
    const SolveResult r = solveWithGnss(d.graph, d.fixes);
    ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
    const double fused = absoluteTrajectoryError(r.T_world_node, d.truth_enu, false).rmse;
    // The inputs: dead reckoning in its own frame is not even in ENU; aligned at its first pose it
    // drifts by tens of metres, and the fixes alone are off by ~3.5 m RMS.
    const Eigen::Isometry3d T0 = d.truth_enu[0] * d.graph.nodes()[0].T_world_node.inverse();
    std::vector<Eigen::Isometry3d> dead;
    for (const Node& n : d.graph.nodes()) dead.push_back(T0 * n.T_world_node);
    const double dead_reckoning = absoluteTrajectoryError(dead, d.truth_enu, false).rmse;
    double fixes_rms = 0;
    for (const GnssFix& f : d.fixes) fixes_rms += (f.enu - d.truth_enu[f.node].translation()).squaredNorm();
    fixes_rms = std::sqrt(fixes_rms / d.fixes.size());
    EXPECT_LT(fused, 1.1) << "seed " << seed;
    EXPECT_LT(fused, 0.35 * fixes_rms);
    EXPECT_LT(fused, 0.2 * dead_reckoning) << dead_reckoning;
    // Refinement reaches at least as good.
    SolveOptions refine;
    refine.refine_iterations = 10;
    const double refined =
        absoluteTrajectoryError(solveWithGnss(d.graph, d.fixes, refine).T_world_node, d.truth_enu, false).rmse;
    EXPECT_LT(refined, fused * 1.02);
  }
}

TEST(Gnss, LatLonOnlyFixesGiveTheHorizontalTrajectory) {
  sim::GnssDriveOptions o;
  o.seed = 5;
  sim::GnssDrive d = sim::simulateGnssDrive(o);
  for (GnssFix& f : d.fixes) f.has_altitude = false;
  const SolveResult r = solveWithGnss(d.graph, d.fixes);
  ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
  double h = 0;
  for (size_t k = 0; k < d.truth_enu.size(); ++k)
    h += (r.T_world_node[k].translation() - d.truth_enu[k].translation()).head<2>().squaredNorm();
  EXPECT_LT(std::sqrt(h / d.truth_enu.size()), 1.2);
}

// Odometry that drifts in yaw as a road vehicle's (an edge every metre, yaw noise 18x roll and
// pitch): the linear fusion ends near the optimum (refinement to convergence) in both the ATE
// against the truth and the objective, with no nonlinear iteration.
TEST(Gnss, YawDriftingOdometryEndsNearTheOptimum) {
  for (std::uint32_t seed : {101u, 102u, 103u}) {
    sim::GnssDriveOptions o;
    o.seed = seed;
    o.step = 1.0;
    o.sigma_translation = 0.01;
    o.sigma_yaw = 0.09 * M_PI / 180;
    o.sigma_roll_pitch = o.sigma_yaw / 18;
    const sim::GnssDrive d = sim::simulateGnssDrive(o);
    const SolveResult linear = solveWithGnss(d.graph, d.fixes);
    ASSERT_EQ(linear.status, SolveStatus::Ok) << linear.message;
    EXPECT_EQ(linear.refine_iterations_done, 0);
    SolveOptions refine;
    refine.refine_iterations = 20;
    const SolveResult optimum = solveWithGnss(d.graph, d.fixes, refine);
    ASSERT_TRUE(optimum.refine_converged) << optimum.message;
    const double ate = absoluteTrajectoryError(linear.T_world_node, d.truth_enu, false).rmse;
    const double ate_optimum = absoluteTrajectoryError(optimum.T_world_node, d.truth_enu, false).rmse;
    EXPECT_LT(ate, 1.1 * ate_optimum) << "seed " << seed;
    EXPECT_LT(linear.objective_final, 2.0 * optimum.objective_final) << "seed " << seed;
  }
}

// A fix measures the antenna, at the lever arm in the node's frame: told the lever arm, the fusion
// gives the node positions it gives when the fixes are at the nodes (same noise); not told, it is
// off by about the arm.
TEST(Gnss, LeverArmOfTheAntennaIsTakenOut) {
  sim::GnssDriveOptions o;
  o.seed = 6;
  const sim::GnssDrive d = sim::simulateGnssDrive(o);
  GnssOptions arm;
  arm.lever_arm = Eigen::Vector3d(0.8, -0.3, 1.6);
  std::vector<GnssFix> at_antenna = d.fixes;
  for (GnssFix& f : at_antenna) f.enu += d.truth_enu[f.node].linear() * arm.lever_arm;
  const double at_nodes =
      absoluteTrajectoryError(solveWithGnss(d.graph, d.fixes).T_world_node, d.truth_enu, false).rmse;
  const SolveResult told = solveWithGnss(d.graph, at_antenna, {}, arm);
  ASSERT_EQ(told.status, SolveStatus::Ok) << told.message;
  const double with_arm = absoluteTrajectoryError(told.T_world_node, d.truth_enu, false).rmse;
  const double without_arm =
      absoluteTrajectoryError(solveWithGnss(d.graph, at_antenna).T_world_node, d.truth_enu, false).rmse;
  EXPECT_NEAR(with_arm, at_nodes, 0.02);
  EXPECT_GT(without_arm, at_nodes + 0.5);
}

TEST(Gnss, TooFewFixesIsAnError) {
  sim::GnssDriveOptions o;
  o.length = 100;
  const sim::GnssDrive d = sim::simulateGnssDrive(o);
  const std::vector<GnssFix> two(d.fixes.begin(), d.fixes.begin() + 2);
  const SolveResult r = solveWithGnss(d.graph, two);
  EXPECT_EQ(r.status, SolveStatus::Failed);
  EXPECT_NE(r.message.find("usable GNSS fixes"), std::string::npos);
}

}  // namespace
}  // namespace barymap::backend
