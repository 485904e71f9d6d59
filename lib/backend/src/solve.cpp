// Back end: solve(), the dispatch over modes, refinement, and the input's frame.
#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>

#include "sparse/factorization.hpp"
#include "stages.hpp"

#include <cstdio>
#include <stdexcept>
#include <utility>

namespace barymap::backend {

const char* toString(Mode mode) { return mode == Mode::Paper ? "paper" : "linear"; }

Mode parseMode(const std::string& text) {
  if (text == "linear") return Mode::Linear;
  if (text == "paper") return Mode::Paper;
  throw std::invalid_argument("unknown mode '" + text + "' (expected linear or paper)");
}

const char* toString(LinearSolverType type) {
  switch (type) {
    case LinearSolverType::Auto: return "auto";
    case LinearSolverType::BlockCholesky: return "block";
    case LinearSolverType::Cholmod: return "cholmod";
  }
  return "auto";
}

LinearSolverType parseLinearSolverType(const std::string& text) {
  if (text == "auto") return LinearSolverType::Auto;
  if (text == "block") return LinearSolverType::BlockCholesky;
  if (text == "cholmod") return LinearSolverType::Cholmod;
  throw std::invalid_argument("unknown linear solver '" + text + "' (expected auto, block or cholmod)");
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

namespace detail {

StageSolution::StageSolution() = default;
StageSolution::StageSolution(StageSolution&&) noexcept = default;
StageSolution& StageSolution::operator=(StageSolution&&) noexcept = default;
StageSolution::~StageSolution() = default;

LinearSolverType resolveLinearSolver(LinearSolverType requested, Mode mode) {
  if (requested != LinearSolverType::Auto) return requested;
  return mode == Mode::Paper ? LinearSolverType::Cholmod : LinearSolverType::BlockCholesky;
}

bool allFinite(const std::vector<Eigen::Isometry3d>& poses) {
  for (const Eigen::Isometry3d& T : poses)
    if (!T.matrix().allFinite()) return false;
  return true;
}

}  // namespace detail

SolveResult solve(const PoseGraph& graph, const SolveOptions& options) {
  SolveResult result;
  Stopwatch watch;
  if (options.frame_prior_rounds < 1) {
    result.message = "frame_prior_rounds must be at least 1";
    return result;
  }
  if (options.anchor_index < 0 || options.anchor_index >= graph.numNodes()) {
    result.message = graph.numNodes() == 0
                         ? "the graph is empty"
                         : "anchor index " + std::to_string(options.anchor_index) + " is out of range";
    return result;
  }
  detail::prepareFactorizations();
  const GraphCheck check = checkGraph(graph, options.anchor_index);
  if (!check.ok) {
    result.message = check.message;
    return result;
  }
  result.stages.push_back({"check graph", watch.lap()});

  try {
    detail::StageSolution solution =
        options.mode == Mode::Paper
            ? detail::solvePaper(graph, options.anchor_index, options.linear_solver, result.stages)
            : detail::solveLinear(graph, options.anchor_index, options, result.stages);
    watch.lap();
    result.rho = solution.rho;
    std::vector<Eigen::Isometry3d>& T = solution.T_anchor_node;
    if (!detail::allFinite(T))
      throw std::runtime_error("the solve produced non-finite poses (measurements or information out of range)");
    // The objective is invariant to a common change of world frame: evaluate in the anchor's.
    result.objective_linear = objective(graph, T);
    result.objective_final = result.objective_linear;
    result.status = SolveStatus::Ok;
    result.message = solution.warning;
    result.objective_initial = objective(graph, graph.poses());
    // The linear mode never hands back worse than it was given: with extreme or inconsistent
    // information its one isotropic weight per edge can be; the paper mode is reported as published.
    if (options.mode == Mode::Linear && result.objective_initial < result.objective_linear) {
      const Eigen::Isometry3d T_anchor_world = graph.nodes()[options.anchor_index].T_world_node.inverse();
      for (int i = 0; i < graph.numNodes(); ++i) T[i] = T_anchor_world * graph.nodes()[i].T_world_node;
      char text[200];
      std::snprintf(text, sizeof text,
                    "the linear solve's 0.5 chi2 %.6g is worse than the input's %.6g (extreme or inconsistent "
                    "information?): the input poses are kept",
                    result.objective_linear, result.objective_initial);
      result.message = text;
      result.objective_final = result.objective_initial;
      solution.factorization.reset();  // refinement analyses afresh from the input
    }
    result.stages.push_back({"objective", watch.lap()});
    detail::refineInto(result, graph, options.anchor_index, T, options, {}, std::move(solution.factorization), watch,
                       "refine: Gauss-Newton on SE(3)");
    // Back into the input frame: the anchor keeps its input pose.
    const Eigen::Isometry3d& T_world_anchor = graph.nodes()[options.anchor_index].T_world_node;
    for (Eigen::Isometry3d& pose : T) pose = T_world_anchor * pose;
    if (!detail::allFinite(T)) throw std::runtime_error("refinement produced non-finite poses");
    result.T_world_node = std::move(T);
  } catch (const std::exception& e) {
    result.status = SolveStatus::Failed;
    result.message = e.what();
    result.T_world_node.clear();
  }
  if (result.status == SolveStatus::Failed) result.objective_initial = objective(graph, graph.poses());
  return result;
}

}  // namespace barymap::backend
