// Back end: outlier edge rejection by path consistency.
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/backend/timing.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace barymap {

namespace {

struct Arc {
  int to;
  int edge;
  bool forward;  // edge.from -> edge.to
};

struct EdgeStats {
  double var_t = 0, var_r = 0;  // mean per-axis variances
  double p = 0.1;               // outlier probability (thresholds scheme)
};

// A candidate path: up to three arcs, ranked by reliability before any transform is composed.
struct Candidate {
  std::array<Arc, 3> arcs;
  int count = 0;
  double score = 1;
};

// A path composed step by step, with its propagated per-axis variances: each step adds its own,
// and the rotation uncertainty accumulated so far swings the step's translation (lever arm).
struct PathSum {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  double var_t = 0, var_r = 0;
  void add(const Eigen::Isometry3d& step, const EdgeStats& s) {
    var_t += s.var_t + var_r * step.translation().squaredNorm();
    var_r += s.var_r;
    T = T * step;
  }
};

bool isChain(const Edge& e) { return e.kind == EdgeKind::Odometry || std::abs(e.from - e.to) == 1; }

}  // namespace

OutlierReport findOutlierEdges(const PoseGraph& graph, const OutlierOptions& options) {
  const Stopwatch watch;
  const int n = graph.numNodes(), m = graph.numEdges();
  OutlierReport report;
  report.verdicts.resize(m);
  std::vector<EdgeStats> stats(m);
  std::vector<double> variances(m);
  for (int e = 0; e < m; ++e) {
    const Matrix6d cov = graph.edges()[e].information.inverse();
    stats[e].var_t = cov.topLeftCorner<3, 3>().trace() / 3.0;
    stats[e].var_r = cov.bottomRightCorner<3, 3>().trace() / 3.0;
    variances[e] = graph.edges()[e].scalarVariance();
  }
  if (m > 0) {
    std::vector<double> sorted = variances;
    std::sort(sorted.begin(), sorted.end());
    const double thres1 = sorted[m / 2], thres2 = sorted[std::min(m - 1, m * 9 / 10)];
    for (int e = 0; e < m; ++e) stats[e].p = variances[e] < thres1 ? 0.1 : (variances[e] < thres2 ? 0.2 : 0.3);
  }
  std::vector<std::vector<Arc>> adj(n);
  for (int e = 0; e < m; ++e) {
    const Edge& edge = graph.edges()[e];
    adj[edge.from].push_back({edge.to, e, true});
    adj[edge.to].push_back({edge.from, e, false});
  }
  // The odometry chain: next[v] is the chain arc v -> v+1 (if any), for the fallback below.
  std::vector<int> next_edge(n, -1);
  std::vector<char> next_forward(n, 1);
  for (int e = 0; e < m; ++e) {
    const Edge& edge = graph.edges()[e];
    if (!isChain(edge) || std::abs(edge.from - edge.to) != 1) continue;
    const int lo = std::min(edge.from, edge.to);
    if (next_edge[lo] < 0) next_edge[lo] = e, next_forward[lo] = edge.from == lo;
  }
  std::vector<Eigen::Isometry3d> forward(m), backward(m);
  for (int e = 0; e < m; ++e) {
    forward[e] = graph.edges()[e].T_from_to;
    backward[e] = forward[e].inverse();
  }
  // stamp[v] == e + 1 marks v as a neighbour of the edge's `to` node; arc_to_j[v] is the arc v -> j.
  std::vector<int> stamp(n, 0);
  std::vector<Arc> arc_to_j(n);
  std::vector<Candidate> candidates;
  // Every comparison is kept until the variances are calibrated.
  struct Comparison {
    Vector6d delta;
    double var_t, var_r;
    std::array<int, 3> edges;
    int count;
  };
  std::vector<std::vector<Comparison>> comparisons(m);
  std::vector<double> q_t, q_r;
  auto record = [&](int e, const PathSum& path, const std::array<int, 3>& edges, int count) {
    Comparison cmp;
    cmp.delta = logSE3(backward[e] * path.T);
    cmp.var_t = path.var_t;
    cmp.var_r = path.var_r;
    cmp.edges = edges;
    cmp.count = count;
    q_t.push_back(cmp.delta.head<3>().squaredNorm() / cmp.var_t);
    q_r.push_back(cmp.delta.tail<3>().squaredNorm() / cmp.var_r);
    comparisons[e].push_back(cmp);
  };
  for (int e = 0; e < m; ++e) {
    const Edge& edge = graph.edges()[e];
    EdgeVerdict& verdict = report.verdicts[e];
    if (isChain(edge) && !options.judge_chain_edges) continue;
    const int i = edge.from, j = edge.to;
    candidates.clear();
    for (const Arc& a : adj[j]) {
      stamp[a.to] = e + 1;
      arc_to_j[a.to] = Arc{j, a.edge, !a.forward};
    }
    auto reliability = [&](const Arc& a) { return 1.0 - stats[a.edge].p; };
    for (const Arc& a : adj[i]) {
      if (a.edge == e) continue;
      if (a.to == j) {  // a parallel edge
        candidates.push_back({{a, a, a}, 1, reliability(a)});
        continue;
      }
      if (stamp[a.to] == e + 1 && arc_to_j[a.to].edge != e) {
        const Arc& c = arc_to_j[a.to];
        candidates.push_back({{a, c, c}, 2, reliability(a) * reliability(c)});
      }
      for (const Arc& b : adj[a.to]) {
        if (b.edge == e || b.edge == a.edge || b.to == i || b.to == j) continue;
        if (stamp[b.to] != e + 1) continue;
        const Arc& c = arc_to_j[b.to];
        if (c.edge == e || c.edge == b.edge) continue;
        candidates.push_back({{a, b, c}, 3, reliability(a) * reliability(b) * reliability(c)});
      }
    }
    if (candidates.empty()) {
      // Fallback: walk up to kChainHops odometry steps from each end to a nearby loop edge
      // (consecutive keyframes' loops are rarely within three edges of each other).
      constexpr int kChainHops = 5;
      // Chain transform and variances from node a to node b along the chain (|a - b| <= hops).
      auto chain = [&](int a, int b, PathSum& path) {
        for (int v = a; v != b; v += (b > a ? 1 : -1)) {
          const int lo = b > a ? v : v - 1;
          if (lo < 0 || next_edge[lo] < 0) return false;
          const int ce = next_edge[lo];
          const bool fwd = (b > a) == static_cast<bool>(next_forward[lo]);
          path.add(fwd ? forward[ce] : backward[ce], stats[ce]);
        }
        return true;
      };
      for (int di = -kChainHops;
           di <= kChainHops && comparisons[e].size() < static_cast<size_t>(options.max_alternatives); ++di) {
        const int a = i + di;
        if (a < 0 || a >= n) continue;
        for (const Arc& arc : adj[a]) {
          if (arc.edge == e || isChain(graph.edges()[arc.edge]) || std::abs(arc.to - j) > kChainHops) continue;
          if (di == 0 && arc.to == j) continue;  // a parallel edge was already considered
          PathSum path;
          path.var_t = stats[e].var_t;
          path.var_r = stats[e].var_r;
          if (!chain(i, a, path)) continue;
          path.add(arc.forward ? forward[arc.edge] : backward[arc.edge], stats[arc.edge]);
          if (!chain(arc.to, j, path)) continue;
          record(e, path, {arc.edge, arc.edge, arc.edge}, 1);
          if (comparisons[e].size() >= static_cast<size_t>(options.max_alternatives)) break;
        }
      }
      verdict.alternatives = static_cast<int>(comparisons[e].size());
      if (!comparisons[e].empty()) continue;
      if (options.reject_uncorroborated && !isChain(edge)) {
        verdict.rejected = true;
        verdict.reason = "no other path of up to three edges corroborates it";
      }
      continue;
    }
    const size_t keep = std::min(candidates.size(), static_cast<size_t>(options.max_alternatives));
    std::partial_sort(candidates.begin(), candidates.begin() + static_cast<long>(keep), candidates.end(),
                      [](const Candidate& x, const Candidate& y) {
                        return x.score != y.score ? x.score > y.score : x.count < y.count;
                      });
    candidates.resize(keep);
    verdict.alternatives = static_cast<int>(keep);
    for (const Candidate& c : candidates) {
      PathSum path;
      path.var_t = stats[e].var_t;
      path.var_r = stats[e].var_r;
      std::array<int, 3> edges{};
      for (int k = 0; k < c.count; ++k) {
        const Arc& a = c.arcs[k];
        path.add(a.forward ? forward[a.edge] : backward[a.edge], stats[a.edge]);
        edges[k] = a.edge;
      }
      record(e, path, edges, c.count);
    }
  }
  // Calibration: most comparisons are between inliers, so the median of the normalised squared
  // discrepancy should be chi2(3)'s median, 2.366. Information matrices of public graphs are often
  // far from calibrated (sphere2500's is ~20x under-confident); the ratio rescales all variances.
  auto medianOf = [](std::vector<double>& v) {
    if (v.empty()) return 2.366;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  const double scale_t = std::max(medianOf(q_t) / 2.366, 1e-6), scale_r = std::max(medianOf(q_r) / 2.366, 1e-6);
  // Decisions use the stated variances (floored); the calibrated ones only arbitrate the second
  // pass below, where a loose agreement is suspect.
  std::vector<std::vector<int>> support(m);
  std::vector<char> support_tight(m, 0);  // the (single) agreeing path also passes calibrated
  for (int e = 0; e < m; ++e) {
    EdgeVerdict& verdict = report.verdicts[e];
    const auto& list = comparisons[e];
    if (list.empty()) continue;
    double mean_var_t = 0, mean_var_r = 0;
    for (const Comparison& c : list) {
      const double vt = std::max(c.var_t, 1e-4), vr = std::max(c.var_r, 3e-6);
      mean_var_t += vt / list.size();
      mean_var_r += vr / list.size();
      const double nt = c.delta.head<3>().squaredNorm(), nr = c.delta.tail<3>().squaredNorm();
      if (nt / vt <= options.chi2_threshold && nr / vr <= options.chi2_threshold) {
        ++verdict.agreeing;
        for (int k = 0; k < c.count; ++k) support[e].push_back(c.edges[k]);
        support_tight[e] = nt / std::max(scale_t * c.var_t, 1e-6) <= options.chi2_threshold &&
                           nr / std::max(scale_r * c.var_r, 1e-8) <= options.chi2_threshold;
      }
    }
    // Alternatives share edges, so they cluster more tightly than independent samples: the IQR
    // verdict also needs most of them to disagree.
    if (list.size() >= 4 && 2 * verdict.agreeing < static_cast<int>(list.size())) {
      for (int c = 0; c < 6 && !verdict.rejected; ++c) {
        std::vector<double> v;
        for (const Comparison& cmp : list) v.push_back(cmp.delta[c]);
        std::sort(v.begin(), v.end());
        const double q1 = v[v.size() / 4], q3 = v[(3 * v.size()) / 4];
        const double floor = std::sqrt(c < 3 ? mean_var_t : mean_var_r);
        const double iqr = std::max(q3 - q1, floor);
        if (0.0 < q1 - options.iqr_factor * iqr || 0.0 > q3 + options.iqr_factor * iqr) {
          verdict.rejected = true;
          verdict.reason = std::string("IQR outlier in ") + (c < 3 ? "translation" : "rotation") + " component " +
                           std::to_string(c % 3) + " against " + std::to_string(list.size()) + " paths";
        }
      }
    } else if (verdict.agreeing == 0) {
      verdict.rejected = true;
      verdict.reason = "disagrees with all " + std::to_string(list.size()) + " alternative paths";
    }
  }
  // Second pass: a loop corroborated by a single path is only as good as that path's loops. Two
  // false loops can agree with each other through true edges (regular graphs such as sphere2500
  // have many alike loop transforms), so a single agreeing path through another weakly supported
  // loop counts only when the agreement is also tight under the calibrated variances.
  auto weak = [&](int e) {
    return !isChain(graph.edges()[e]) && !report.verdicts[e].rejected && report.verdicts[e].agreeing <= 1;
  };
  std::vector<int> demote;
  for (int e = 0; e < m; ++e) {
    if (report.verdicts[e].rejected || report.verdicts[e].agreeing != 1 || report.verdicts[e].alternatives >= 4)
      continue;
    // A tight agreement exempts the loop only when its path is closed by odometry: a path of three
    // loop edges through a weak loop is how two false loops corroborate each other.
    int loops_in_path = 0;
    for (int other : support[e]) loops_in_path += other != e && !isChain(graph.edges()[other]);
    if (support_tight[e] && loops_in_path <= 1) continue;
    for (int other : support[e])
      if (other != e && weak(other)) {
        demote.push_back(e);
        break;
      }
  }
  for (int e : demote) {
    report.verdicts[e].rejected = true;
    report.verdicts[e].reason = "its only agreeing path runs through another weakly supported loop";
  }
  for (const EdgeVerdict& v : report.verdicts) report.rejected += v.rejected;
  report.seconds = watch.elapsed();
  return report;
}

PoseGraph withoutRejectedEdges(const PoseGraph& graph, const OutlierReport& report) {
  PoseGraph out;
  for (const Node& node : graph.nodes()) out.addNode(node.id, node.T_world_node);
  for (int e = 0; e < graph.numEdges(); ++e) {
    if (report.verdicts[e].rejected) continue;
    const Edge& edge = graph.edges()[e];
    out.addEdge(graph.nodes()[edge.from].id, graph.nodes()[edge.to].id, edge.T_from_to, edge.information, edge.kind);
  }
  return out;
}

}  // namespace barymap
