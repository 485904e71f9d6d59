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

using namespace barymap;

int main(int argc, char** argv) {
  const int drives = argc > 1 ? std::atoi(argv[1]) : 10;
  std::printf("%5s %12s %12s %12s %12s %10s %12s\n", "drive", "drift %", "fixes rms", "linear ATE", "refined ATE",
              "linear s", "lat/lon ATE");
  double sum_linear = 0, worst_linear = 0, sum_refined = 0;
  for (int s = 1; s <= drives; ++s) {
    sim::GnssDriveOptions o;
    o.seed = static_cast<std::uint32_t>(s);
    if (const char* r = std::getenv("GNSS_SIGMA_R")) o.sigma_rotation = std::atof(r);
    const sim::GnssDrive d = sim::simulateGnssDrive(o);
    // Drift of dead reckoning: its end-point error after aligning the first pose, per path length.
    const Eigen::Isometry3d T0 = d.truth_enu[0] * d.graph.nodes()[0].T_world_node.inverse();
    const double drift = (T0 * d.graph.nodes().back().T_world_node.translation() - d.truth_enu.back().translation()).norm();
    double fix_rms = 0;
    for (const GnssFix& f : d.fixes) fix_rms += (f.enu - d.truth_enu[f.node].translation()).squaredNorm();
    fix_rms = std::sqrt(fix_rms / d.fixes.size());
    const Stopwatch watch;
    const SolveResult lin = solveWithGnss(d.graph, d.fixes);
    const double seconds = watch.elapsed();
    SolveOptions refine;
    refine.refine_iterations = 10;
    const SolveResult ref = solveWithGnss(d.graph, d.fixes, refine);
    std::vector<GnssFix> planar = d.fixes;
    for (GnssFix& f : planar) f.has_altitude = false;
    const SolveResult flat = solveWithGnss(d.graph, planar);
    const double a_lin = absoluteTrajectoryError(lin.T_world_node, d.truth_enu, false).rmse;
    const double a_ref = absoluteTrajectoryError(ref.T_world_node, d.truth_enu, false).rmse;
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
      std::printf("      linear horizontal %.3f vertical %.3f\n", std::sqrt(lh / d.truth_enu.size()), std::sqrt(lv / d.truth_enu.size()));
    sum_linear += a_lin, worst_linear = std::max(worst_linear, a_lin), sum_refined += a_ref;
    std::printf("%5d %11.2f%% %12.3f %12.3f %12.3f %10.4f %12.3f\n", s, 100 * drift / o.length, fix_rms, a_lin, a_ref,
                seconds, h);
  }
  std::printf("linear: mean %.3f m, worst %.3f m; refined: mean %.3f m\n", sum_linear / drives, worst_linear,
              sum_refined / drives);
  return 0;
}
