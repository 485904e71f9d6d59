// Back end: the solve call. Turns a pose graph into optimised poses.
//
// Modes:
//  * Mode::Linear (default): the accurate linear solver. Three sparse linear solves on the
//    paper's virtual-node / barycentric equations, information weighted, no nonlinear iteration.
//  * Mode::Paper: the paper's method as written (one joint solve of A p_acc = 0 with one
//    variance per edge, node axes of length rho, rho from the quartic J1 + J2, frames by SVD).
// Either can be followed by `refine_iterations` Gauss-Newton steps on SE(3).
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <optional>
#include <string>
#include <vector>

namespace barymap {

enum class Mode { Linear, Paper };
const char* toString(Mode mode);
// Parses "linear" or "paper"; throws std::invalid_argument otherwise.
Mode parseMode(const std::string& text);

struct SolveOptions {
  Mode mode = Mode::Linear;
  // Index of the anchor node; its input pose is kept and the solution is expressed in the input
  // frame. Default: node 0 (the first node added).
  int anchor_index = 0;
  // Gauss-Newton iterations on SE(3) after the linear solution (0 = none).
  int refine_iterations = 0;
  // Refinement stops when the relative decrease of the objective falls below this.
  // (1e-6: the 7th digit of 0.5 chi2; on sphere2500 and parking-garage the optimum to 1.0000x after
  // 2-3 iterations, where 1e-10 spent one more factorisation for nothing)
  double refine_relative_tolerance = 1e-6;
  // Linear mode: weight of the prior that ties each free frame to the rotation of the first
  // stage, relative to the pull of the node's translation rows (see linear_solver.cpp).
  double frame_prior_weight = 0.015;
  // Linear mode: how many times stage 2 is solved, the prior re-centred each time on the frames
  // of the previous solve (a fixed-point iteration; each round is one more triangular solve with
  // the same factorisation, ~2 ms on sphere2500). 1 = stage 1's frames only. Measured
  // (0.5 chi2 / optimum, rounds 1/2/3/5): sphere2500 1.089/1.065/1.057/1.052, mrob_sphere
  // 1.44/1.21/1.14/1.09, parking-garage 1.069/1.072/1.071/1.069.
  int frame_prior_rounds = 1;
};

enum class SolveStatus { Ok, NotConverged, Failed };
const char* toString(SolveStatus status);

struct StageTime {
  std::string name;
  double seconds = 0.0;
};

struct SolveResult {
  SolveStatus status = SolveStatus::Failed;
  std::string message;                       // why, when not Ok
  std::vector<Eigen::Isometry3d> T_world_node;  // by node index, in the input frame
  double rho = 1.0;                          // map scale (paper mode; 1 in linear mode)
  std::vector<StageTime> stages;             // per-stage wall times
  double objective_initial = 0.0;            // objective at the input poses
  double objective_linear = 0.0;             // objective after the linear stage
  double objective_final = 0.0;              // objective of the returned poses
  int refine_iterations_done = 0;
  bool refine_converged = false;
  double totalSeconds() const;
};

SolveResult solve(const PoseGraph& graph, const SolveOptions& options = {});

}  // namespace barymap
