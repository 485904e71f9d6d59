// Benchmark: GNSS fusion on simulated 2 km drives (about 2 % odometry drift, fixes every 10 m at
// sigma_h 1.5 m, sigma_v 3 m, vertices in an arbitrary local frame). Prints per drive the ATE in
// ENU with no alignment: dead reckoning (aligned on the first pose only: it has no ENU frame),
// fixes alone, the linear fusion, and the fusion refined.
#include <barymap/backend/gnss.hpp>
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/sim/gnss_drive_sim.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

namespace sim = barymap::sim;
using namespace barymap::backend;

// A drive fused linearly and refined: the end-point drift of dead reckoning (per path length), both
// results, their ENU ATE with no alignment, and the linear solve's time.
struct Fused {
  double drift = 0.0, seconds = 0.0, linear_ate = 0.0, refined_ate = 0.0;
  SolveResult linear, refined;
};

Fused fuse(const sim::GnssDrive& d, double length) {
  Fused f;
  const Eigen::Isometry3d T0 = d.truth_enu[0] * d.graph.nodes()[0].T_world_node.inverse();
  f.drift = (T0 * d.graph.nodes().back().T_world_node.translation() - d.truth_enu.back().translation()).norm() / length;
  const Stopwatch watch;
  f.linear = solveWithGnss(d.graph, d.fixes);
  f.seconds = watch.elapsed();
  SolveOptions refine;
  refine.refine_iterations = 10;
  f.refined = solveWithGnss(d.graph, d.fixes, refine);
  f.linear_ate = absoluteTrajectoryError(f.linear.T_world_node, d.truth_enu, false).rmse;
  f.refined_ate = absoluteTrajectoryError(f.refined.T_world_node, d.truth_enu, false).rmse;
  return f;
}

// Drives whose odometry drifts mostly in yaw, as a road vehicle's (issue 15): an edge every metre,
// translation 0.01 m per axis, yaw 0.09 deg and roll / pitch yaw_over_roll_pitch times less per
// edge. Prints linear and refined ATE and objective side by side, and the objective of the joint
// solve alone (no up-axis and position stages); returns the worst ATE and objective ratios.
std::pair<double, double> yawDrives(int drives, double yaw_over_roll_pitch, bool print) {
  double worst_ate = 0, worst_objective = 0;
  for (int s = 1; s <= drives; ++s) {
    sim::GnssDriveOptions o;
    o.seed = static_cast<std::uint32_t>(100 + s);
    o.step = 1.0;
    o.sigma_translation = 0.01;
    o.sigma_yaw = 0.09 * M_PI / 180;
    o.sigma_roll_pitch = o.sigma_yaw / yaw_over_roll_pitch;
    const sim::GnssDrive d = sim::simulateGnssDrive(o);
    const Fused f = fuse(d, o.length);
    const double objective_ratio = f.linear.objective_final / f.refined.objective_final;
    worst_ate = std::max(worst_ate, f.linear_ate / f.refined_ate);
    worst_objective = std::max(worst_objective, objective_ratio);
    if (print) {
      GnssOptions joint_only;
      joint_only.tilt_prior_weight = 0;
      const SolveResult joint = solveWithGnss(d.graph, d.fixes, {}, joint_only);
      std::printf("%5d %8.1f %11.2f%% %12.3f %12.3f %8.3f %12.1f %12.1f %8.2f %10.1f %10.4f\n", s, yaw_over_roll_pitch,
                  100 * f.drift, f.linear_ate, f.refined_ate, f.linear_ate / f.refined_ate, f.linear.objective_final,
                  f.refined.objective_final, objective_ratio, joint.objective_final, f.seconds);
    }
  }
  return {worst_ate, worst_objective};
}

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "yaw") {
    const int drives = argc > 2 ? std::atoi(argv[2]) : 3;
    std::printf("%5s %8s %12s %12s %12s %8s %12s %12s %8s %10s %10s\n", "drive", "yaw/rp", "drift %", "linear ATE",
                "refined ATE", "ratio", "linear obj", "refined obj", "ratio", "joint obj", "linear s");
    yawDrives(drives, 18.0, true);
    std::printf("sweep of yaw / roll-pitch noise (worst ratios linear / refined over %d drives: ATE, objective):\n",
                drives);
    for (const double r : {1.0, 3.0, 10.0, 18.0, 30.0}) {
      const auto [ate, objective] = yawDrives(drives, r, false);
      std::printf("  %5.1f: %.3f %.2f\n", r, ate, objective);
    }
    return 0;
  }
  const int drives = argc > 1 ? std::atoi(argv[1]) : 10;
  std::printf("%5s %12s %12s %12s %12s %10s %12s\n", "drive", "drift %", "fixes rms", "linear ATE", "refined ATE",
              "linear s", "lat/lon ATE");
  double sum_linear = 0, worst_linear = 0, sum_refined = 0;
  for (int s = 1; s <= drives; ++s) {
    sim::GnssDriveOptions o;
    o.seed = static_cast<std::uint32_t>(s);
    if (const char* r = std::getenv("GNSS_SIGMA_R")) o.sigma_rotation = std::atof(r);
    const sim::GnssDrive d = sim::simulateGnssDrive(o);
    double fix_rms = 0;
    for (const GnssFix& f : d.fixes) fix_rms += (f.enu - d.truth_enu[f.node].translation()).squaredNorm();
    fix_rms = std::sqrt(fix_rms / d.fixes.size());
    const Fused fused = fuse(d, o.length);
    const SolveResult& lin = fused.linear;
    std::vector<GnssFix> planar = d.fixes;
    for (GnssFix& f : planar) f.has_altitude = false;
    const SolveResult flat = solveWithGnss(d.graph, planar);
    const double a_lin = fused.linear_ate, a_ref = fused.refined_ate;
    // Lat/lon-only: horizontal error only (the altitude is relative).
    double h = 0;
    for (size_t k = 0; k < d.truth_enu.size(); ++k)
      h += (flat.T_world_node[k].translation() - d.truth_enu[k].translation()).head<2>().squaredNorm();
    h = std::sqrt(h / d.truth_enu.size());
    double lh = 0, lv = 0;
    for (size_t k = 0; k < d.truth_enu.size(); ++k) {
      const Eigen::Vector3d e = lin.T_world_node[k].translation() - d.truth_enu[k].translation();
      lh += e.head<2>().squaredNorm(), lv += e.z() * e.z();
    }
    if (std::getenv("GNSS_DEBUG"))
      std::printf("      linear horizontal %.3f vertical %.3f\n", std::sqrt(lh / d.truth_enu.size()),
                  std::sqrt(lv / d.truth_enu.size()));
    sum_linear += a_lin, worst_linear = std::max(worst_linear, a_lin), sum_refined += a_ref;
    std::printf("%5d %11.2f%% %12.3f %12.3f %12.3f %10.4f %12.3f\n", s, 100 * fused.drift, fix_rms, a_lin, a_ref,
                fused.seconds, h);
  }
  std::printf("linear: mean %.3f m, worst %.3f m; refined: mean %.3f m\n", sum_linear / drives, worst_linear,
              sum_refined / drives);
  return 0;
}
