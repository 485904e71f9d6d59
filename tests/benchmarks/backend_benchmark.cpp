// Benchmark: every back-end mode side by side with a nonlinear baseline (Ceres LM to convergence)
// on the same graph, on the shared pose-graph benchmarks and on generated graphs of 1k to 1M
// nodes. Prints time, objective (0.5 chi2, GTSAM convention), ATE when a truth is known, the time
// ratios, and for generated graphs the peak memory of a solve (in a child process).
//
//   backend_benchmark [--sizes 1000,10000,100000] [--with-1m] [--ceres-max-nodes 20000] [--save DIR]
//     --save writes each generated graph to DIR/generated_N.g2o, for --repeat and `barymap optimize`.
//   backend_benchmark --repeat GRAPH.g2o N [--refine R]
//     N default solves of one graph in this process (as a library user repeats them), each's wall
//     time on a line, then the median: what tests/benchmarks/gtsam_side_by_side.py --in-process
//     compares with GTSAM's runs, which also share one process.
#include <barymap/backend/cores.hpp>
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#ifdef BARYMAP_HAVE_CERES
#include "ceres_baseline.hpp"
#endif

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace io = barymap::io;
namespace sim = barymap::sim;
namespace bench = barymap::bench;
using namespace barymap::backend;

namespace {

struct Row {
  std::string graph, method;
  double seconds = 0.0, objective = 0.0, ate = -1.0;
  double peak_mb = -1.0;
};

void print(const Row& r, double ceres_seconds) {
  std::printf("%-26s %-26s %10.4f s %16.6f", r.graph.c_str(), r.method.c_str(), r.seconds, r.objective);
  if (r.ate >= 0)
    std::printf("  ATE %8.4f m", r.ate);
  else
    std::printf("  %14s", "");
  if (ceres_seconds > 0) std::printf("  ceres/this %7.1fx", ceres_seconds / r.seconds);
  if (r.peak_mb >= 0) std::printf("  peak %7.0f MB", r.peak_mb);
  std::printf("\n");
  std::fflush(stdout);
}

double ateOf(const std::vector<Eigen::Isometry3d>& est, const std::vector<Eigen::Isometry3d>* truth) {
  return truth ? absoluteTrajectoryError(est, *truth).rmse : -1.0;
}

// A configuration of the back end: mode, refinement, frame-prior rounds.
struct Method {
  Mode mode = Mode::Linear;
  int refine = 0;
  int rounds = 1;
  std::string name() const {
    return std::string(toString(mode)) + (rounds > 1 ? " (" + std::to_string(rounds) + " prior rounds)" : "") +
           (refine ? " + refine " + std::to_string(refine) : "");
  }
};

Row runMode(const std::string& name, const PoseGraph& g, const Method& method,
            const std::vector<Eigen::Isometry3d>* truth) {
  SolveOptions o;
  o.mode = method.mode;
  o.refine_iterations = method.refine;
  o.frame_prior_rounds = method.rounds;
  const Stopwatch watch;
  const SolveResult r = solve(g, o);
  Row row;
  row.graph = name;
  row.method = method.name();
  row.seconds = watch.elapsed();
  if (r.status == SolveStatus::Failed) {
    std::printf("%-26s %-26s FAILED: %s\n", name.c_str(), row.method.c_str(), r.message.c_str());
    return row;
  }
  row.objective = r.objective_final;
  row.ate = ateOf(r.T_world_node, truth);
  return row;
}

// Solves in a forked child so that the peak resident memory is that of this solve alone.
Row runIsolated(const std::string& name, const PoseGraph& g, const Method& method,
                const std::vector<Eigen::Isometry3d>* truth) {
  int fds[2];
  if (pipe(fds) != 0) return runMode(name, g, method, truth);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    rusage before{};
    getrusage(RUSAGE_SELF, &before);
    Row r = runMode(name, g, method, truth);
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    double values[4] = {r.seconds, r.objective, r.ate, usage.ru_maxrss / 1024.0};
    if (write(fds[1], values, sizeof values) != sizeof values) _exit(1);
    _exit(0);
  }
  close(fds[1]);
  double values[4] = {0, 0, -1, -1};
  const bool ok = read(fds[0], values, sizeof values) == sizeof values;
  close(fds[0]);
  waitpid(pid, nullptr, 0);
  Row row;
  row.graph = name;
  row.method = method.name();
  if (!ok) {
    std::printf("%-26s %-26s child failed\n", name.c_str(), row.method.c_str());
    return row;
  }
  row.seconds = values[0];
  row.objective = values[1];
  row.ate = values[2];
  row.peak_mb = values[3];
  return row;
}

void benchmarkGraph(const std::string& name, const PoseGraph& g, const std::vector<Eigen::Isometry3d>* truth,
                    bool isolated, int ceres_max_nodes) {
  double ceres_seconds = 0.0;
  std::optional<Row> ceres_row;
#ifdef BARYMAP_HAVE_CERES
  if (g.numNodes() <= ceres_max_nodes) {
    const bench::CeresOutcome c = bench::solveWithCeres(g, 0);
    Row r;
    r.graph = name;
    r.method = "ceres LM (" + std::to_string(c.iterations) + " it)";
    r.seconds = c.seconds;
    r.objective = objective(g, c.T_world_node);
    r.ate = ateOf(c.T_world_node, truth);
    ceres_seconds = c.seconds;
    ceres_row = r;
  }
#else
  (void)ceres_max_nodes;
#endif
  Row input;
  input.graph = name;
  input.method = "input (initial guess)";
  input.objective = objective(g, g.poses());
  input.ate = ateOf(g.poses(), truth);
  print(input, 0.0);
  if (ceres_row) print(*ceres_row, 0.0);
  for (const Method& method : {Method{Mode::Linear, 0, 1}, Method{Mode::Linear, 0, 3}, Method{Mode::Linear, 10, 1},
                               Method{Mode::Paper, 0, 1}}) {
    if (method.mode == Mode::Paper && g.numNodes() > 200000) continue;  // same system as linear's stage 2
    if (method.rounds > 1 && g.numNodes() > 200000) continue;
    const Row r = isolated ? runIsolated(name, g, method, truth) : runMode(name, g, method, truth);
    print(r, ceres_seconds);
  }
  std::printf("\n");
}

}  // namespace

// --repeat: N solves of one graph in this process.
int repeatSolves(const std::string& path, int runs, int refine) {
  const io::LoadedGraph g = io::readGraph(path);
  SolveOptions options;
  options.refine_iterations = refine;
  std::vector<double> seconds;
  for (int r = 0; r < runs; ++r) {
    const Stopwatch watch;
    const SolveResult result = solve(g.graph, options);
    seconds.push_back(watch.elapsed());
    if (result.status == SolveStatus::Failed) {
      std::fprintf(stderr, "solve failed: %s\n", result.message.c_str());
      return 1;
    }
    std::printf("run %d: %.6f s, 0.5 chi2 %.7f\n", r, seconds.back(), result.objective_final);
  }
  std::vector<double> sorted = seconds;
  std::sort(sorted.begin(), sorted.end());
  std::printf("median %.6f s (min %.6f, max %.6f, %d runs)\n", sorted[sorted.size() / 2], sorted.front(), sorted.back(),
              runs);
  return 0;
}

int main(int argc, char** argv) {
  std::printf("dense kernels: %s\n", barymap::backend::denseKernelsName());  // the vector code timed
  if (argc >= 4 && !std::strcmp(argv[1], "--repeat")) {
    const int refine = argc >= 6 && !std::strcmp(argv[4], "--refine") ? std::stoi(argv[5]) : 0;
    return repeatSolves(argv[2], std::stoi(argv[3]), refine);
  }
  std::vector<int> sizes = {1000, 10000, 100000};
  int ceres_max_nodes = 20000;
  std::string save_dir;
  for (int k = 1; k < argc; ++k) {
    if (!std::strcmp(argv[k], "--with-1m"))
      sizes.push_back(1000000);
    else if (!std::strcmp(argv[k], "--sizes") && k + 1 < argc) {
      sizes.clear();
      std::stringstream ss(argv[++k]);
      for (std::string s; std::getline(ss, s, ',');) sizes.push_back(std::stoi(s));
    } else if (!std::strcmp(argv[k], "--ceres-max-nodes") && k + 1 < argc)
      ceres_max_nodes = std::stoi(argv[++k]);
    else if (!std::strcmp(argv[k], "--save") && k + 1 < argc)
      save_dir = argv[++k];
    else {
      std::fprintf(stderr,
                   "usage: backend_benchmark [--sizes N,N,...] [--with-1m] [--ceres-max-nodes N] [--save DIR]\n"
                   "       backend_benchmark --repeat GRAPH.g2o N [--refine R]\n");
      return 2;
    }
  }
  std::printf("%-26s %-26s %12s %16s\n", "graph", "method", "time", "0.5 chi2");
  const std::string dir = std::string(BARYMAP_SHARED_DIR) + "/data/posegraph/";
  if (!std::filesystem::exists(dir + "sphere2500.g2o")) {
    std::printf("shared pose graphs not found in %s: skipping them\n\n", dir.c_str());
  } else {
    const std::vector<Eigen::Isometry3d> sphere_truth =
        io::readGraph(dir + "sphere2500_groundtruth_poses.g2o").graph.poses();
    for (const char* file : {"sphere2500.g2o", "parking-garage.g2o", "smallGrid3D.g2o", "tinyGrid3D.g2o",
                             "sphere_bignoise_vertex3.g2o", "mrob_sphere.g2o"}) {
      const io::LoadedGraph g = io::readGraph(dir + file);
      benchmarkGraph(file, g.graph, std::string(file) == "sphere2500.g2o" ? &sphere_truth : nullptr, false,
                     ceres_max_nodes);
    }
  }
  for (int n : sizes) {
    sim::PoseGraphSimOptions o;
    o.num_poses = n;
    o.laps = 3;
    o.lap_radius = n / (2.0 * M_PI * o.laps);  // ~1 m steps
    o.loop_radius = 2.0;
    o.sigma_rotation = 0.002;
    o.sigma_translation = 0.02;
    const Stopwatch watch;
    const sim::SimulatedPoseGraph s = sim::simulatePoseGraph(o);
    std::printf("generated %d poses, %d loop edges (%.2f s)\n", n, s.loop_edges, watch.elapsed());
    if (!save_dir.empty())
      io::writeGraph(save_dir + "/generated_" + std::to_string(n) + ".g2o", s.graph, io::GraphFormat::G2o);
    benchmarkGraph("generated " + std::to_string(n), s.graph, &s.truth, true, ceres_max_nodes);
  }
  return 0;
}
