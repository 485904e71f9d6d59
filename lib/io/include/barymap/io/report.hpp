// I/O: the JSON form of a back-end solve, shared by `barymap optimize` and `barymap map`.
#pragma once

#include <barymap/backend/solve.hpp>
#include <barymap/io/json.hpp>

namespace barymap::io {

// mode, status, message, rho, nodes, edges, objective_before/after (and after the linear stage),
// refine iterations, and the per-stage times in `stages` (name -> seconds).
Json solveReport(const backend::PoseGraph& graph, const backend::SolveOptions& options,
                 const backend::SolveResult& result);

}  // namespace barymap::io
