// Back end (internal): the solver stages behind solve() and solveWithGnss(). Poses are
// T_anchor_node: the anchor's frame is the stage's world frame (solve() maps them into the input
// frame).
#pragma once

#include <barymap/backend/pose_graph.hpp>
#include <barymap/backend/solve_options.hpp>
#include <barymap/backend/timing.hpp>

#include <memory>
#include <string>
#include <vector>

namespace barymap::backend {
struct SolveResult;
}

namespace barymap::backend::detail {

class Factorization;

struct StageSolution {
  std::vector<Eigen::Isometry3d> T_anchor_node;
  double rho = 1.0;
  std::string warning;  // non-empty when the result is usable but suspect
  // A factorisation of the same pattern sharing the solver's analysis, when it made one (linear
  // mode): refinement with the same anchor factors the same pattern.
  std::unique_ptr<Factorization> factorization;
  StageSolution();
  StageSolution(StageSolution&&) noexcept;
  StageSolution& operator=(StageSolution&&) noexcept;
  ~StageSolution();
};

// The factorisation a mode uses for `requested` (Auto resolved: CHOLMOD for the paper mode, the
// block Cholesky otherwise).
LinearSolverType resolveLinearSolver(LinearSolverType requested, Mode mode);

// Every pose finite (no NaN or infinity in any entry).
bool allFinite(const std::vector<Eigen::Isometry3d>& poses);

// The paper's method as written (Process 2 + Process 4).
StageSolution solvePaper(const PoseGraph& graph, int anchor, LinearSolverType linear_solver,
                         std::vector<StageTime>& stages);

// The accurate linear default: three sparse solves (linear_solver.cpp).
StageSolution solveLinear(const PoseGraph& graph, int anchor, const SolveOptions& options,
                          std::vector<StageTime>& stages);

struct RefineOutcome {
  int iterations = 0;
  bool converged = false;
  double objective = 0.0;  // edge objective at the returned poses (no GNSS term)
};

// GNSS fixes as unary factors of the refinement, with the antenna's lever arm in the node frame.
struct RefineFixes {
  const std::vector<GnssFix>* fixes = nullptr;
  Eigen::Vector3d lever_arm = Eigen::Vector3d::Zero();
};

// Gauss-Newton on SE(3) from the given poses (in the anchor's frame, anchor fixed).
// anchor < 0: no node is held (GNSS fixes, as unary factors, fix the gauge). `factorization`: one
// already analysed on the same graph and anchor, if there is one (else one is made here).
RefineOutcome refineGaussNewton(const PoseGraph& graph, int anchor, std::vector<Eigen::Isometry3d>& T_anchor_node,
                                int max_iterations, double relative_tolerance, LinearSolverType linear_solver,
                                const RefineFixes& fixes = {}, std::unique_ptr<Factorization> factorization = nullptr);

// The refinement tail of every solve: when options.refine_iterations > 0, refines `T` in place and
// records the outcome in `result` (iterations, convergence, final objective, status and message)
// with a stage time of `watch`'s lap named `stage`.
void refineInto(SolveResult& result, const PoseGraph& graph, int anchor, std::vector<Eigen::Isometry3d>& T,
                const SolveOptions& options, const RefineFixes& fixes, std::unique_ptr<Factorization> factorization,
                Stopwatch& watch, const char* stage);

}  // namespace barymap::backend::detail
