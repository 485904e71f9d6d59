// Back end (internal): the solver stages behind solve(). Poses are T_anchor_node: the anchor's
// frame is the solve's world frame (solve() maps them into the input frame).
#pragma once

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>

#include <functional>
#include <memory>
#include <vector>

namespace barymap::detail {

class BlockSymbolic;

struct StageSolution {
  std::vector<Eigen::Isometry3d> T_anchor_node;
  double rho = 1.0;
  std::string warning;  // non-empty when the result is usable but suspect
  // The block pattern's symbolic analysis, when the solver made one (linear mode): refinement
  // with the same anchor factors the same pattern and reuses it.
  std::shared_ptr<const BlockSymbolic> symbolic;
};

// The paper's method as written (Process 2 + Process 4).
StageSolution solvePaper(const PoseGraph& graph, int anchor, std::vector<StageTime>& stages);

// objectiveStats, its two halves on two threads only when `concurrent` (and the graph is large).
ObjectiveStats objectiveStats(const PoseGraph& graph, const std::vector<Eigen::Isometry3d>& T_world_nodes,
                              bool concurrent);

// The accurate linear default (three sparse solves, see linear_solver.cpp). `background`, if
// given, is handed to the helper thread (threads.hpp) as work for when the factorisations leave
// it idle, and is finished when this returns; it must not throw.
StageSolution solveLinear(const PoseGraph& graph, int anchor, double frame_prior_weight,
                          int frame_prior_rounds, std::vector<StageTime>& stages,
                          const std::function<void()>& background = {});

struct RefineOutcome {
  int iterations = 0;
  bool converged = false;
  double objective = 0.0;  // edge objective at the returned poses (no GNSS term)
};

// Gauss-Newton on SE(3) from the given poses (in the anchor's frame, anchor fixed).
// anchor < 0: no node is held (GNSS fixes, as unary factors, fix the gauge). `symbolic`: the
// analysis of the same graph with the same anchor, if one was made (else one is made here).
RefineOutcome refineGaussNewton(const PoseGraph& graph, int anchor,
                                std::vector<Eigen::Isometry3d>& T_anchor_node, int max_iterations,
                                double relative_tolerance, const std::vector<GnssFix>* fixes = nullptr,
                                const Eigen::Vector3d& lever_arm = Eigen::Vector3d::Zero(),
                                std::shared_ptr<const BlockSymbolic> symbolic = nullptr);

}  // namespace barymap::detail
