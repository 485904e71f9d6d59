// Benchmark: outlier rejection on the shared graphs with 10 % of the loop edges replaced by false
// loops (`outlier_benchmark [fraction] [seeds]`). Prints, per graph and seed: false loops dropped, true edges dropped,
// rejection time next to the solve time, and (sphere2500) the ATE against a solve with exactly the false loops removed.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>

namespace io = barymap::io;
namespace sim = barymap::sim;
using namespace barymap::backend;

int main(int argc, char** argv) {
  const double fraction = argc > 1 ? std::atof(argv[1]) : 0.10;
  const std::uint32_t seeds = argc > 2 ? static_cast<std::uint32_t>(std::atoi(argv[2])) : 3;
  const std::string dir = std::string(BARYMAP_SHARED_DIR) + "/data/posegraph/";
  if (!std::filesystem::exists(dir + "sphere2500.g2o")) {
    std::printf("shared pose graphs not found in %s\n", dir.c_str());
    return 0;
  }
  const auto truth = io::readGraph(dir + "sphere2500_groundtruth_poses.g2o").graph.poses();
  std::printf("%-20s %4s %8s %12s %12s %10s %10s %12s %12s\n", "graph", "seed", "false", "false drop", "true drop",
              "reject s", "solve s", "ATE", "ATE clean");
  for (const char* file : {"sphere2500.g2o", "parking-garage.g2o"}) {
    const PoseGraph original = io::readGraph(dir + file).graph;
    // Outlier-free: nothing should go.
    const OutlierReport clean_report = findOutlierEdges(original);
    std::printf("%-20s %4s %8d %12s %11.2f%% %10.4f\n", file, "-", 0, "-",
                100.0 * clean_report.rejected / original.numEdges(), clean_report.seconds);
    for (std::uint32_t seed = 1; seed <= seeds; ++seed) {
      std::vector<int> false_edges;
      const PoseGraph g = sim::injectFalseLoops(original, fraction, seed, false_edges);
      const std::set<int> is_false(false_edges.begin(), false_edges.end());
      const OutlierReport r = findOutlierEdges(g);
      int false_dropped = 0, true_dropped = 0;
      for (int e = 0; e < g.numEdges(); ++e)
        if (r.verdicts[e].rejected) (is_false.count(e) ? false_dropped : true_dropped)++;
      if (std::getenv("OUTLIER_DEBUG"))
        for (int e : false_edges)
          if (!r.verdicts[e].rejected)
            std::printf("  kept false edge %d (%d-%d): %d alternatives, %d agree\n", e, g.edges()[e].from,
                        g.edges()[e].to, r.verdicts[e].alternatives, r.verdicts[e].agreeing);
      const Stopwatch watch;
      const SolveResult solved = solve(withoutRejectedEdges(g, r));
      const double solve_seconds = watch.elapsed();
      OutlierReport exact;
      exact.verdicts.resize(g.numEdges());
      for (int e : false_edges) exact.verdicts[e].rejected = true;
      const SolveResult reference = solve(withoutRejectedEdges(g, exact));
      double ate = -1, ate_clean = -1;
      if (std::string(file) == "sphere2500.g2o" && solved.status != SolveStatus::Failed) {
        ate = absoluteTrajectoryError(solved.T_world_node, truth).rmse;
        ate_clean = absoluteTrajectoryError(reference.T_world_node, truth).rmse;
      }
      std::printf("%-20s %4u %8zu %11.1f%% %11.2f%% %10.4f %10.4f %12.4f %12.4f%s\n", file, seed, false_edges.size(),
                  100.0 * false_dropped / false_edges.size(),
                  100.0 * true_dropped / (g.numEdges() - false_edges.size()), r.seconds, solve_seconds, ate, ate_clean,
                  solved.status == SolveStatus::Failed ? ("  solve failed: " + solved.message).c_str() : "");
    }
  }
  return 0;
}
