// Back end: optimize(), the sequence every caller runs (see optimize.hpp).
#include <barymap/backend/optimize.hpp>

#include <utility>

namespace barymap::backend {

OptimizeResult optimize(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options) {
  return optimize(PoseGraph(graph), fixes, options);  // the result holds a copy either way
}

OptimizeResult optimize(PoseGraph&& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options) {
  OptimizeResult out;
  if (options.reject_outliers) out.outliers = findOutlierEdges(graph, options.outliers);
  out.graph = out.outliers.rejected > 0 ? withoutRejectedEdges(graph, out.outliers) : std::move(graph);
  const bool enough_fixes = static_cast<int>(fixes.size()) >= options.gnss.min_fixes;
  if (!fixes.empty() && !enough_fixes)
    out.warnings.push_back("only " + std::to_string(fixes.size()) + " usable GNSS fixes (at least " +
                           std::to_string(options.gnss.min_fixes) +
                           " needed): solving without GNSS, the result is not georeferenced");
  if (enough_fixes) {
    out.solve = solveWithGnss(out.graph, fixes, options.solve, options.gnss);
    out.gnss_used = out.solve.status != SolveStatus::Failed;
  } else {
    out.solve = solve(out.graph, options.solve);
  }
  return out;
}

}  // namespace barymap::backend
