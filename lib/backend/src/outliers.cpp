// Back end: outlier edge rejection by path consistency.
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/backend/timing.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace barymap::backend {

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

// Every comparison of an edge with another path between its nodes, kept until the variances are
// calibrated.
struct Comparison {
  Vector6d delta;
  double var_t, var_r;
  std::array<int, 3> edges;
  int count;
};

// The search, phase by phase: each edge's statistics and the graph's arcs; per judged edge the
// other paths of up to three edges (or along the odometry chain to a nearby loop) and their
// discrepancies; the calibration of the variances; the verdicts; the demotion of loops that only
// weakly supported loops corroborate.
class OutlierSearch {
 public:
  OutlierSearch(const PoseGraph& graph, const OutlierOptions& options)
      : graph_(graph), options_(options), n_(graph.numNodes()), m_(graph.numEdges()) {
    report_.verdicts.resize(m_);
    comparisons_.resize(m_);
    edgeStatistics();
    arcs();
  }

  OutlierReport run() {
    std::vector<int> stamp(n_, 0);
    std::vector<Arc> arc_to_j(n_);
    for (int e = 0; e < m_; ++e) {
      if (isChain(graph_.edges()[e]) && !options_.judge_chain_edges) continue;
      std::vector<Candidate> candidates = shortPaths(e, stamp, arc_to_j);
      if (candidates.empty())
        chainFallback(e);
      else
        compare(e, candidates);
    }
    judge();
    demoteWeaklySupported();
    for (const EdgeVerdict& v : report_.verdicts) report_.rejected += v.rejected;
    return std::move(report_);
  }

 private:
  // Per-axis variances, and the outlier probability by the edge's variance among all (median and
  // 90th percentile thresholds).
  void edgeStatistics() {
    stats_.resize(m_);
    std::vector<double> variances(m_);
    for (int e = 0; e < m_; ++e) {
      const Matrix6d cov = graph_.edges()[e].information.inverse();
      stats_[e].var_t = cov.topLeftCorner<3, 3>().trace() / 3.0;
      stats_[e].var_r = cov.bottomRightCorner<3, 3>().trace() / 3.0;
      variances[e] = graph_.edges()[e].scalarVariance();
    }
    if (m_ == 0) return;
    std::vector<double> sorted = variances;
    std::sort(sorted.begin(), sorted.end());
    const double thres1 = sorted[m_ / 2], thres2 = sorted[std::min(m_ - 1, m_ * 9 / 10)];
    for (int e = 0; e < m_; ++e) stats_[e].p = variances[e] < thres1 ? 0.1 : (variances[e] < thres2 ? 0.2 : 0.3);
  }

  // Arcs both ways, the odometry chain (next_edge_[v]: the chain edge v -> v+1, if any) and each
  // edge's transform both ways.
  void arcs() {
    adj_.resize(n_);
    next_edge_.assign(n_, -1);
    next_forward_.assign(n_, 1);
    forward_.resize(m_);
    backward_.resize(m_);
    for (int e = 0; e < m_; ++e) {
      const Edge& edge = graph_.edges()[e];
      adj_[edge.from].push_back({edge.to, e, true});
      adj_[edge.to].push_back({edge.from, e, false});
    }
    for (int e = 0; e < m_; ++e) {
      const Edge& edge = graph_.edges()[e];
      if (!isChain(edge) || std::abs(edge.from - edge.to) != 1) continue;
      const int lo = std::min(edge.from, edge.to);
      if (next_edge_[lo] < 0) next_edge_[lo] = e, next_forward_[lo] = edge.from == lo;
    }
    for (int e = 0; e < m_; ++e) {
      forward_[e] = graph_.edges()[e].T_from_to;
      backward_[e] = forward_[e].inverse();
    }
  }

  double reliability(const Arc& a) const { return 1.0 - stats_[a.edge].p; }
  const Eigen::Isometry3d& step(const Arc& a) const { return a.forward ? forward_[a.edge] : backward_[a.edge]; }

  // The parallel edges and the paths of two and three edges from the edge's `from` to its `to`.
  // stamp[v] == e + 1 marks v as a neighbour of `to`; arc_to_j[v] is then the arc v -> to.
  std::vector<Candidate> shortPaths(int e, std::vector<int>& stamp, std::vector<Arc>& arc_to_j) const {
    const int i = graph_.edges()[e].from, j = graph_.edges()[e].to;
    std::vector<Candidate> candidates;
    for (const Arc& a : adj_[j]) {
      stamp[a.to] = e + 1;
      arc_to_j[a.to] = Arc{j, a.edge, !a.forward};
    }
    for (const Arc& a : adj_[i]) {
      if (a.edge == e) continue;
      if (a.to == j) {  // a parallel edge
        candidates.push_back({{a, a, a}, 1, reliability(a)});
        continue;
      }
      if (stamp[a.to] == e + 1 && arc_to_j[a.to].edge != e) {
        const Arc& c = arc_to_j[a.to];
        candidates.push_back({{a, c, c}, 2, reliability(a) * reliability(c)});
      }
      for (const Arc& b : adj_[a.to]) {
        if (b.edge == e || b.edge == a.edge || b.to == i || b.to == j) continue;
        if (stamp[b.to] != e + 1) continue;
        const Arc& c = arc_to_j[b.to];
        if (c.edge == e || c.edge == b.edge) continue;
        candidates.push_back({{a, b, c}, 3, reliability(a) * reliability(b) * reliability(c)});
      }
    }
    return candidates;
  }

  void record(int e, const PathSum& path, const std::array<int, 3>& edges, int count) {
    Comparison cmp;
    cmp.delta = logSE3(backward_[e] * path.T);
    cmp.var_t = path.var_t;
    cmp.var_r = path.var_r;
    cmp.edges = edges;
    cmp.count = count;
    q_t_.push_back(cmp.delta.head<3>().squaredNorm() / cmp.var_t);
    q_r_.push_back(cmp.delta.tail<3>().squaredNorm() / cmp.var_r);
    comparisons_[e].push_back(cmp);
  }

  PathSum startPath(int e) const {
    PathSum path;
    path.var_t = stats_[e].var_t;
    path.var_r = stats_[e].var_r;
    return path;
  }

  // The most reliable candidates (options.max_alternatives), each composed and compared.
  void compare(int e, std::vector<Candidate>& candidates) {
    const size_t keep = std::min(candidates.size(), static_cast<size_t>(options_.max_alternatives));
    std::partial_sort(candidates.begin(), candidates.begin() + static_cast<long>(keep), candidates.end(),
                      [](const Candidate& x, const Candidate& y) {
                        return x.score != y.score ? x.score > y.score : x.count < y.count;
                      });
    candidates.resize(keep);
    report_.verdicts[e].alternatives = static_cast<int>(keep);
    for (const Candidate& c : candidates) {
      PathSum path = startPath(e);
      std::array<int, 3> edges{};
      for (int k = 0; k < c.count; ++k) {
        path.add(step(c.arcs[k]), stats_[c.arcs[k].edge]);
        edges[k] = c.arcs[k].edge;
      }
      record(e, path, edges, c.count);
    }
  }

  // Chain transform and variances from node a to node b along the odometry chain.
  bool chain(int a, int b, PathSum& path) const {
    for (int v = a; v != b; v += (b > a ? 1 : -1)) {
      const int lo = b > a ? v : v - 1;
      if (lo < 0 || next_edge_[lo] < 0) return false;
      const int ce = next_edge_[lo];
      const bool fwd = (b > a) == static_cast<bool>(next_forward_[lo]);
      path.add(fwd ? forward_[ce] : backward_[ce], stats_[ce]);
    }
    return true;
  }

  // Without a short path: walk up to kChainHops odometry steps from each end to a nearby loop
  // edge (consecutive keyframes' loops are rarely within three edges of each other).
  void chainFallback(int e) {
    constexpr int kChainHops = 5;
    const Edge& edge = graph_.edges()[e];
    const int i = edge.from, j = edge.to;
    const auto full = [&]() { return comparisons_[e].size() >= static_cast<size_t>(options_.max_alternatives); };
    for (int di = -kChainHops; di <= kChainHops && !full(); ++di) {
      const int a = i + di;
      if (a < 0 || a >= n_) continue;
      for (const Arc& arc : adj_[a]) {
        if (arc.edge == e || isChain(graph_.edges()[arc.edge]) || std::abs(arc.to - j) > kChainHops) continue;
        if (di == 0 && arc.to == j) continue;  // a parallel edge was already considered
        PathSum path = startPath(e);
        if (!chain(i, a, path)) continue;
        path.add(step(arc), stats_[arc.edge]);
        if (!chain(arc.to, j, path)) continue;
        record(e, path, {arc.edge, arc.edge, arc.edge}, 1);
        if (full()) break;
      }
    }
    EdgeVerdict& verdict = report_.verdicts[e];
    verdict.alternatives = static_cast<int>(comparisons_[e].size());
    if (comparisons_[e].empty() && options_.reject_uncorroborated && !isChain(edge)) {
      verdict.rejected = true;
      verdict.reason = "no other path of up to three edges corroborates it";
    }
  }

  // Calibration: most comparisons are between inliers, so the median of the normalised squared
  // discrepancy should be chi2(3)'s median, 2.366. Information matrices of public graphs are often
  // far from calibrated (sphere2500's is ~20x under-confident); the ratio rescales all variances.
  static double calibration(std::vector<double>& q) {
    if (q.empty()) return 1.0;
    std::nth_element(q.begin(), q.begin() + static_cast<long>(q.size() / 2), q.end());
    return std::max(q[q.size() / 2] / 2.366, 1e-6);
  }

  // First pass: each edge against its paths. Decisions use the stated variances (floored); the
  // calibrated ones only arbitrate the second pass, where a loose agreement is suspect.
  void judge() {
    const double scale_t = calibration(q_t_), scale_r = calibration(q_r_);
    support_.resize(m_);
    support_tight_.assign(m_, 0);
    for (int e = 0; e < m_; ++e) {
      EdgeVerdict& verdict = report_.verdicts[e];
      const auto& list = comparisons_[e];
      if (list.empty()) continue;
      double mean_var_t = 0, mean_var_r = 0;
      for (const Comparison& c : list) {
        const double vt = std::max(c.var_t, 1e-4), vr = std::max(c.var_r, 3e-6);
        mean_var_t += vt / list.size();
        mean_var_r += vr / list.size();
        const double nt = c.delta.head<3>().squaredNorm(), nr = c.delta.tail<3>().squaredNorm();
        if (nt / vt <= options_.chi2_threshold && nr / vr <= options_.chi2_threshold) {
          ++verdict.agreeing;
          for (int k = 0; k < c.count; ++k) support_[e].push_back(c.edges[k]);
          support_tight_[e] = nt / std::max(scale_t * c.var_t, 1e-6) <= options_.chi2_threshold &&
                              nr / std::max(scale_r * c.var_r, 1e-8) <= options_.chi2_threshold;
        }
      }
      // Alternatives share edges, so they cluster more tightly than independent samples: the IQR
      // verdict also needs most of them to disagree.
      if (list.size() >= 4 && 2 * verdict.agreeing < static_cast<int>(list.size())) {
        iqrVerdict(list, mean_var_t, mean_var_r, verdict);
      } else if (verdict.agreeing == 0) {
        verdict.rejected = true;
        verdict.reason = "disagrees with all " + std::to_string(list.size()) + " alternative paths";
      }
    }
  }

  void iqrVerdict(const std::vector<Comparison>& list, double mean_var_t, double mean_var_r,
                  EdgeVerdict& verdict) const {
    for (int c = 0; c < 6 && !verdict.rejected; ++c) {
      std::vector<double> v;
      for (const Comparison& cmp : list) v.push_back(cmp.delta[c]);
      std::sort(v.begin(), v.end());
      const double q1 = v[v.size() / 4], q3 = v[(3 * v.size()) / 4];
      const double floor = std::sqrt(c < 3 ? mean_var_t : mean_var_r);
      const double iqr = std::max(q3 - q1, floor);
      if (0.0 < q1 - options_.iqr_factor * iqr || 0.0 > q3 + options_.iqr_factor * iqr) {
        verdict.rejected = true;
        verdict.reason = std::string("IQR outlier in ") + (c < 3 ? "translation" : "rotation") + " component " +
                         std::to_string(c % 3) + " against " + std::to_string(list.size()) + " paths";
      }
    }
  }

  // Second pass: a loop corroborated by a single path is only as good as that path's loops. Two
  // false loops can agree with each other through true edges (regular graphs such as sphere2500
  // have many alike loop transforms), so a single agreeing path through another weakly supported
  // loop counts only when the agreement is also tight under the calibrated variances.
  void demoteWeaklySupported() {
    const auto weak = [&](int e) {
      return !isChain(graph_.edges()[e]) && !report_.verdicts[e].rejected && report_.verdicts[e].agreeing <= 1;
    };
    std::vector<int> demote;
    for (int e = 0; e < m_; ++e) {
      const EdgeVerdict& verdict = report_.verdicts[e];
      if (verdict.rejected || verdict.agreeing != 1 || verdict.alternatives >= 4) continue;
      // A tight agreement exempts the loop only when its path is closed by odometry: a path of
      // three loop edges through a weak loop is how two false loops corroborate each other.
      int loops_in_path = 0;
      for (int other : support_[e]) loops_in_path += other != e && !isChain(graph_.edges()[other]);
      if (support_tight_[e] && loops_in_path <= 1) continue;
      if (std::any_of(support_[e].begin(), support_[e].end(), [&](int other) { return other != e && weak(other); }))
        demote.push_back(e);
    }
    for (int e : demote) {
      report_.verdicts[e].rejected = true;
      report_.verdicts[e].reason = "its only agreeing path runs through another weakly supported loop";
    }
  }

  const PoseGraph& graph_;
  const OutlierOptions& options_;
  const int n_, m_;
  OutlierReport report_;
  std::vector<EdgeStats> stats_;
  std::vector<std::vector<Arc>> adj_;
  std::vector<int> next_edge_;
  std::vector<char> next_forward_;
  std::vector<Eigen::Isometry3d> forward_, backward_;
  std::vector<std::vector<Comparison>> comparisons_;
  std::vector<double> q_t_, q_r_;          // normalised squared discrepancies of every comparison
  std::vector<std::vector<int>> support_;  // per edge, the edges of its agreeing paths
  std::vector<char> support_tight_;        // the (single) agreeing path also passes calibrated
};

}  // namespace

OutlierReport findOutlierEdges(const PoseGraph& graph, const OutlierOptions& options) {
  const Stopwatch watch;
  OutlierReport report = OutlierSearch(graph, options).run();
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

}  // namespace barymap::backend
