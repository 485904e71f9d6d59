// Back end: the solve call. Turns a pose graph into optimised poses (modes: solve_options.hpp).
#pragma once

#include <barymap/backend/old_names.hpp>

#include <barymap/backend/pose_graph.hpp>
#include <barymap/backend/solve_options.hpp>
#include <barymap/backend/timing.hpp>

#include <optional>
#include <string>
#include <vector>

namespace barymap::backend {

enum class SolveStatus { Ok, NotConverged, Failed };
const char* toString(SolveStatus status);

struct SolveResult {
  SolveStatus status = SolveStatus::Failed;
  std::string message;                          // why, when not Ok
  std::vector<Eigen::Isometry3d> T_world_node;  // by node index, in the input frame
  double rho = 1.0;                             // map scale (paper mode; 1 in linear mode)
  std::vector<StageTime> stages;                // per-stage wall times
  double objective_initial = 0.0;               // objective at the input poses
  double objective_linear = 0.0;                // objective after the linear stage
  double objective_final = 0.0;                 // objective of the returned poses
  int refine_iterations_done = 0;
  bool refine_converged = false;
  double totalSeconds() const;
};

SolveResult solve(const PoseGraph& graph, const SolveOptions& options = {});

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using SolveResult BARYMAP_OLD_NAME(SolveResult) = backend::SolveResult;
using SolveStatus BARYMAP_OLD_NAME(SolveStatus) = backend::SolveStatus;
using backend::solve;
using backend::toString;
}  // namespace barymap
