// Back end: the one way from a pose graph to a solution, for `barymap optimize`, `barymap map`
// and library users alike: outlier rejection (when asked) -> GNSS fusion (when enough fixes are
// given) or the plain solve -> refinement (when asked).
#pragma once

#include <barymap/backend/old_names.hpp>

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/solve.hpp>

#include <string>
#include <vector>

namespace barymap::backend {

struct OptimizeOptions {
  SolveOptions solve;
  bool reject_outliers = false;
  OutlierOptions outliers;
  GnssOptions gnss;
};

struct OptimizeResult {
  SolveResult solve;                  // poses by node index (of `graph` below, the same nodes as the input)
  PoseGraph graph;                    // the graph that was solved: the input without the rejected edges
  OutlierReport outliers;             // verdicts over the input's edges (empty unless rejection was asked)
  bool gnss_used = false;             // the poses are in the fixes' ENU frame
  std::vector<std::string> warnings;  // usable but to be read: e.g. too few fixes for GNSS
};

// Solves `graph` with the fixes (node indices into `graph`; none for a plain solve). With fewer
// than options.gnss.min_fixes fixes the solve runs without them, with a warning.
OptimizeResult optimize(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options = {});
// The same, the graph moved into the result rather than copied (a caller done with it).
OptimizeResult optimize(PoseGraph&& graph, const std::vector<GnssFix>& fixes, const OptimizeOptions& options = {});

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using OptimizeOptions BARYMAP_OLD_NAME(OptimizeOptions) = backend::OptimizeOptions;
using OptimizeResult BARYMAP_OLD_NAME(OptimizeResult) = backend::OptimizeResult;
using backend::optimize;
}  // namespace barymap
