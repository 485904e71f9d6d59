// Back end: solve(), the dispatch over modes, refinement, timings and frames.
#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>

#include "anchored_layout.hpp"
#include "solvers.hpp"
#include "threads.hpp"

#include <utility>
#include <stdexcept>

namespace barymap {

const char* toString(Mode mode) { return mode == Mode::Paper ? "paper" : "linear"; }

Mode parseMode(const std::string& text) {
  if (text == "linear") return Mode::Linear;
  if (text == "paper") return Mode::Paper;
  throw std::invalid_argument("unknown mode '" + text + "' (expected linear or paper)");
}

const char* toString(SolveStatus status) {
  switch (status) {
    case SolveStatus::Ok: return "ok";
    case SolveStatus::NotConverged: return "not_converged";
    case SolveStatus::Failed: return "failed";
  }
  return "failed";
}

double SolveResult::totalSeconds() const {
  double s = 0.0;
  for (const StageTime& st : stages) s += st.seconds;
  return s;
}

SolveResult solve(const PoseGraph& graph, const SolveOptions& options) {
  SolveResult result;
  detail::Stopwatch watch;
  if (options.frame_prior_rounds < 1) {
    result.message = "frame_prior_rounds must be at least 1";
    return result;
  }
  if (options.anchor_index < 0 || options.anchor_index >= graph.numNodes()) {
    result.message = graph.numNodes() == 0 ? "the graph is empty"
                                           : "anchor index " + std::to_string(options.anchor_index) +
                                                 " is out of range";
    return result;
  }
  // BLAS threads settled before any thread of ours starts (see threads.hpp), then the helper
  // started, to be running when the first split wants it (a new thread runs ~60-170 us later).
  detail::setBlasThreads(detail::blasThreads());
  detail::startHelper();
  const GraphCheck check = checkGraph(graph, options.anchor_index);
  if (!check.ok) {
    result.message = check.message;
    return result;
  }
  result.stages.push_back({"check graph", watch.lap()});
  // The input's objective is only reported: the linear mode has the helper thread evaluate it
  // where the factorisations leave it idle; otherwise it is evaluated at the end.
  bool initial_done = false;
  auto initialObjective = [&] {
    result.objective_initial = detail::objectiveStats(graph, graph.poses(), false).objective;
    initial_done = true;
  };

  try {
    detail::StageSolution solution =
        options.mode == Mode::Paper
            ? detail::solvePaper(graph, options.anchor_index, result.stages)
            : detail::solveLinear(graph, options.anchor_index, options.frame_prior_weight,
                                  options.frame_prior_rounds, result.stages, initialObjective);
    watch.lap();
    result.rho = solution.rho;
    std::vector<Eigen::Isometry3d>& T = solution.T_anchor_node;
    // The objective is invariant to a common change of world frame: evaluate in the anchor's.
    result.objective_linear = objective(graph, T);
    result.objective_final = result.objective_linear;
    result.status = SolveStatus::Ok;
    result.message = solution.warning;
    result.stages.push_back({"objective", watch.lap()});

    if (options.refine_iterations > 0) {
      const detail::RefineOutcome refined =
          detail::refineGaussNewton(graph, options.anchor_index, T, options.refine_iterations,
                                    options.refine_relative_tolerance, nullptr,
                                    Eigen::Vector3d::Zero(), solution.symbolic);
      result.refine_iterations_done = refined.iterations;
      result.refine_converged = refined.converged;
      result.objective_final = refined.iterations > 0 ? refined.objective : result.objective_linear;
      if (!refined.converged) {
        result.status = SolveStatus::NotConverged;
        result.message = "refinement stopped after " + std::to_string(refined.iterations) +
                         " iterations before converging";
      }
      result.stages.push_back({"refine: Gauss-Newton on SE(3)", watch.lap()});
    }
    // Back into the input frame: the anchor keeps its input pose.
    const Eigen::Isometry3d& T_world_anchor = graph.nodes()[options.anchor_index].T_world_node;
    for (Eigen::Isometry3d& pose : T) pose = T_world_anchor * pose;
    result.T_world_node = std::move(T);
  } catch (const std::exception& e) {
    result.status = SolveStatus::Failed;
    result.message = e.what();
    result.T_world_node.clear();
  }
  if (!initial_done) result.objective_initial = objective(graph, graph.poses());
  return result;
}

}  // namespace barymap
