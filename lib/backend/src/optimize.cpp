// Back end: optimize(), the sequence every caller runs (see optimize.hpp).
#include <barymap/backend/optimize.hpp>

#include <utility>

namespace barymap::backend {

namespace {

// The rest of optimize() once out.graph holds the graph to solve.
void solveInto(OptimizeResult& out, const std::vector<GnssFix>& fixes, const OptimizeOptions& options) {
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
}

}  // namespace

OptimizeResult optimize(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options) {
  OptimizeResult out;
  if (options.reject_outliers) out.outliers = findOutlierEdges(graph, options.outliers);
  out.graph = out.outliers.rejected > 0 ? withoutRejectedEdges(graph, out.outliers) : graph;
  solveInto(out, fixes, options);
  return out;
}

OptimizeResult optimize(PoseGraph&& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options) {
  OptimizeResult out;
  if (options.reject_outliers) out.outliers = findOutlierEdges(graph, options.outliers);
  out.graph = out.outliers.rejected > 0 ? withoutRejectedEdges(graph, out.outliers) : std::move(graph);
  solveInto(out, fixes, options);
  return out;
}

}  // namespace barymap::backend
