// Back end: outlier edge rejection by path consistency (paper, section 6, after its reference [2]).
//
// For every edge i->j, alternative transforms between i and j come from parallel edges and from
// paths of two (i->k->j) and three (i->k->l->j) other edges. Each edge gets an outlier probability
// from its variance by the paper's thresholds scheme (0.1 / 0.2 / 0.3 below the 50th / 90th
// percentile of the graph's variances / above); paths are ranked by the product of (1 - p) of
// their edges and the best `max_alternatives` are kept. Each alternative is compared with the edge
// through delta = Log(T_ij^-1 T_alt), split into translation and rotation vector:
//  * with at least 4 alternatives, the paper's IQR rule per component: the edge (delta = 0) is an
//    outlier when it lies outside [Q1 - 1.5 IQR, Q3 + 1.5 IQR] of the alternatives in any
//    component (the IQR floored by the propagated standard deviation);
//  * with fewer, the edge passes when any alternative agrees within a chi-square bound
//    (3 dof, 99.9 %) of the variance propagated along the path;
//  * an edge with no alternative at all is kept when it is a chain edge (consecutive nodes,
//    odometry) and rejected as uncorroborated otherwise.
// Cost: O(E d^2) for maximum degree d (a stamp array makes each membership test O(1)); no
// all-pairs path search.
#pragma once

#include <barymap/backend/old_names.hpp>

#include <barymap/backend/pose_graph.hpp>

#include <string>
#include <vector>

namespace barymap::backend {

struct OutlierOptions {
  int max_alternatives = 9;
  double chi2_threshold = 16.27;  // 3 dof, 99.9 %
  double iqr_factor = 1.5;
  bool reject_uncorroborated = true;
  bool judge_chain_edges = false;  // odometry chain edges are kept unless this is set
};

struct EdgeVerdict {
  bool rejected = false;
  std::string reason;    // why, when rejected
  int alternatives = 0;  // paths compared
  int agreeing = 0;      // of those, within the chi-square bound
};

struct OutlierReport {
  std::vector<EdgeVerdict> verdicts;  // by edge index
  int rejected = 0;
  double seconds = 0.0;
};

OutlierReport findOutlierEdges(const PoseGraph& graph, const OutlierOptions& options = {});

// The graph with the rejected edges removed (nodes unchanged).
PoseGraph withoutRejectedEdges(const PoseGraph& graph, const OutlierReport& report);

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using EdgeVerdict BARYMAP_OLD_NAME(EdgeVerdict) = backend::EdgeVerdict;
using OutlierOptions BARYMAP_OLD_NAME(OutlierOptions) = backend::OutlierOptions;
using OutlierReport BARYMAP_OLD_NAME(OutlierReport) = backend::OutlierReport;
using backend::findOutlierEdges;
using backend::withoutRejectedEdges;
}  // namespace barymap
