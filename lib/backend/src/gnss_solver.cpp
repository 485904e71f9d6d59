// Back end: GNSS fusion by the barycentric equations of fixes in the ENU node (see gnss.hpp).
#include <barymap/backend/gnss.hpp>
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>

#include "anchored_layout.hpp"
#include "edge_normals.hpp"
#include "frames.hpp"
#include "sparse/factorization.hpp"
#include "stages.hpp"

#include <algorithm>

namespace barymap::backend {

namespace {

using detail::AnchoredLayout;
using detail::BlockSystem;

using EdgeNormal = Eigen::Matrix<double, 8, 8>;

// The joint system over (p_i, M_i) in ENU: the edges' rows, the fixes and a prior tying each M_i
// to a rotation with weight mu_i. Its matrix does not depend on the prior's centre, so it is
// factored once per coordinate group (x and y with the horizontal fix weights, z with the
// vertical) and each round re-centres the prior in the right-hand side only.
class JointEnuSystem {
 public:
  JointEnuSystem(const PoseGraph& graph, const std::vector<EdgeNormal>& edge_normals, const std::vector<GnssFix>& fixes,
                 const GnssOptions& gnss, std::vector<double> mu, bool any_altitude, LinearSolverType linear_solver)
      : layout_(graph, -1), n_(graph.numNodes()), mu_(std::move(mu)) {
    const LinearSolverType type = detail::resolveLinearSolver(linear_solver, Mode::Linear);
    for (int group = 0; group < 2; ++group) {
      const int cols = group == 0 ? 2 : 1;
      BlockSystem system(4, layout_.num_free, layout_.pairs, cols);
      const Eigen::MatrixXd g = Eigen::MatrixXd::Zero(8, cols), none = Eigen::MatrixXd::Zero(4, cols);
      for (int e = 0; e < graph.numEdges(); ++e) {
        const Edge& edge = graph.edges()[e];
        detail::addEdgeNormal(system, layout_, e, edge.from, edge.to, edge_normals[e], g, none);
      }
      Eigen::Vector4d a(1.0, gnss.lever_arm.x(), gnss.lever_arm.y(), gnss.lever_arm.z());
      for (const GnssFix& f : fixes) {
        if (group == 1 && !f.has_altitude) continue;
        const double w = group == 0 ? 1.0 / (f.sigma_h * f.sigma_h) : 1.0 / (f.sigma_v * f.sigma_v);
        system.addDiagonal(f.node, w * a * a.transpose());
        if (group == 0)
          system.rhs(f.node).col(0) += w * f.enu.x() * a, system.rhs(f.node).col(1) += w * f.enu.y() * a;
        else
          system.rhs(f.node).col(0) += w * f.enu.z() * a;
      }
      if (group == 1 && !any_altitude) {
        // Lat/lon only: the first node's altitude and vertical axis come from its input pose
        // (odometry graphs are gravity aligned in practice): p_0z = 0, M_0's z row = R_0^T e_z.
        const Eigen::Vector3d up_in_node =
            graph.nodes()[0].T_world_node.linear().transpose() * Eigen::Vector3d::UnitZ();
        const double w = 1e6;
        system.addDiagonal(0, w * Eigen::Matrix4d::Identity());
        system.rhs(0).col(0).tail<3>() += w * up_in_node;
      }
      Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
      for (int i = 0; i < n_; ++i) {
        P.bottomRightCorner<3, 3>() = mu_[i] * Eigen::Matrix3d::Identity();
        system.addDiagonal(i, P);
      }
      group_[group].rhs = system.rhs();
      group_[group].factorization = detail::makeFactorization(type);
      group_[group].factorization->analyze(layout_.num_free, layout_.pairs, 4);
      if (!group_[group].factorization->factorize(system))
        throw std::runtime_error(detail::factorizationFailure("GNSS fusion", group_[group].factorization->error()));
    }
  }

  // Rows per node: p (3) then m_x, m_y, m_z (3 each), as a 4 x 3 block, with the prior centred
  // on `priors`.
  std::vector<Eigen::Matrix<double, 4, 3>> solve(const std::vector<Eigen::Matrix3d>& priors) {
    std::vector<Eigen::Matrix<double, 4, 3>> out(n_, Eigen::Matrix<double, 4, 3>::Zero());
    for (int group = 0; group < 2; ++group) {
      Eigen::MatrixXd rhs = group_[group].rhs;
      for (int i = 0; i < n_; ++i) {
        const Eigen::Matrix3d RT = priors[i].transpose();  // row l, column c: R(c, l)
        if (group == 0)
          rhs.block(4 * i + 1, 0, 3, 2) += mu_[i] * RT.leftCols(2);
        else
          rhs.block(4 * i + 1, 0, 3, 1) += mu_[i] * RT.col(2);
      }
      const Eigen::MatrixXd X = group_[group].factorization->solve(rhs);
      for (int i = 0; i < n_; ++i) {
        if (group == 0)
          out[i].leftCols(2) = X.block(4 * i, 0, 4, 2);
        else
          out[i].col(2) = X.block(4 * i, 0, 4, 1);
      }
    }
    return out;
  }

 private:
  AnchoredLayout layout_;
  int n_;
  std::vector<double> mu_;
  struct Group {
    Eigen::MatrixXd rhs;  // without the prior's centre
    std::unique_ptr<detail::Factorization> factorization;
  } group_[2];
};

// Stage (4): the ENU node's up axis seen from each node, g_i = R_i^T e_z, from the rotation rows
// of that one direction, g_j = R_ij^T g_i (equations (2)-(4) minus (1) for a virtual node on the
// ENU node's z axis, M_G = I), weighted by the edge's rotation information across g_j,
// Q = [g_j]x^T Omega_R [g_j]x at the joint solve's g_j, with a prior g_i = g_i^joint of weight
// mu_i. The up axis does not change with heading, so the fixes' hold on heading is untouched.
std::vector<Eigen::Vector3d> solveUpAxes(const PoseGraph& graph, const AnchoredLayout& layout,
                                         const std::vector<Eigen::Vector3d>& g0, const std::vector<double>& mu,
                                         detail::Factorization& factorization) {
  const int n = graph.numNodes();
  BlockSystem system(3, layout.num_free, layout.pairs, 1);
  const Eigen::Matrix<double, 6, 1> none = Eigen::Matrix<double, 6, 1>::Zero();
  const Eigen::Vector3d x_anchor = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 6, 6> G;
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const Eigen::Matrix3d A = edge.T_from_to.linear().transpose();
    const Eigen::Matrix3d omega =
        0.5 * (edge.information.bottomRightCorner<3, 3>() + edge.information.bottomRightCorner<3, 3>().transpose());
    const Eigen::Matrix3d S = skew(g0[edge.to]);
    const Eigen::Matrix3d Q = S.transpose() * omega * S;
    G << A.transpose() * Q * A, -A.transpose() * Q, -Q * A, Q;
    detail::addEdgeNormal(system, layout, e, edge.from, edge.to, G, none, x_anchor);
  }
  for (int i = 0; i < n; ++i) {
    system.addDiagonal(i, mu[i] * Eigen::Matrix3d::Identity());
    system.rhs(i) += mu[i] * g0[i];
  }
  const Eigen::MatrixXd X = detail::factorAndSolve(factorization, system, "GNSS fusion (up axes)");
  std::vector<Eigen::Vector3d> g(n);
  for (int i = 0; i < n; ++i) g[i] = X.block<3, 1>(3 * i, 0);
  return g;
}

// Stage (5): positions with the frames fixed, the edges' translation rows (stage 3 of the linear
// mode) and the fixes p_i = g_i - R_i l. Lat/lon only: the first node keeps its altitude `z0`.
std::vector<Eigen::Vector3d> solvePositions(const PoseGraph& graph, const AnchoredLayout& layout,
                                            const std::vector<Eigen::Matrix3d>& R, const std::vector<GnssFix>& fixes,
                                            const Eigen::Vector3d& lever_arm, bool any_altitude, double z0,
                                            detail::Factorization& factorization) {
  BlockSystem system(3, layout.num_free, layout.pairs, 1);
  detail::addRotatedPositionRows(graph, layout, R, system);
  for (const GnssFix& f : fixes) {
    const double wh = 1.0 / (f.sigma_h * f.sigma_h), wv = f.has_altitude ? 1.0 / (f.sigma_v * f.sigma_v) : 0.0;
    const Eigen::Vector3d w(wh, wh, wv);
    system.addDiagonal(f.node, Eigen::Matrix3d(w.asDiagonal()));
    system.rhs(f.node) += w.cwiseProduct(f.enu - R[f.node] * lever_arm);
  }
  if (!any_altitude) {
    const double w = 1e6;
    system.addDiagonal(0, Eigen::Matrix3d(Eigen::Vector3d(0, 0, w).asDiagonal()));
    system.rhs(0)(2, 0) += w * z0;
  }
  const Eigen::MatrixXd X = detail::factorAndSolve(factorization, system, "GNSS fusion (positions)");
  std::vector<Eigen::Vector3d> p(graph.numNodes());
  for (int i = 0; i < graph.numNodes(); ++i) p[i] = X.block<3, 1>(3 * i, 0);
  return p;
}

}  // namespace

Eigen::Isometry3d alignToFixes(const std::vector<Eigen::Vector3d>& antenna, const std::vector<GnssFix>& fixes) {
  const bool any_altitude = std::any_of(fixes.begin(), fixes.end(), [](const GnssFix& f) { return f.has_altitude; });
  std::vector<Eigen::Vector3d> to;
  for (const GnssFix& f : fixes) to.push_back(f.enu);
  if (any_altitude) return alignRigid(antenna, to);
  std::vector<Eigen::Vector3d> from = antenna;
  for (auto& v : from) v.z() = 0;
  for (auto& v : to) v.z() = 0;
  return alignRigid(from, to);  // planar points: the best rotation is about z
}

namespace {

// (4) Roll and pitch from the odometry's rotation rows of the up axis: the joint solve's free
// frames take them from translation rows, which a drive's odometry knows far less well than its
// tilt (docs/benchmarks.md, GNSS). Each frame is turned about a horizontal axis onto its new up,
// so its heading stays the joint solve's. (5) Positions with those frames and the fixes: the joint
// solve's positions follow its free frames, not these.
void uprightFrames(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const SolveOptions& options,
                   const GnssOptions& gnss, const std::vector<double>& mu, bool any_altitude,
                   std::vector<Eigen::Matrix3d>& R, std::vector<Eigen::Vector3d>& p, SolveResult& result,
                   Stopwatch& watch) {
  const int n = graph.numNodes();
  const AnchoredLayout free_layout(graph, -1);
  const std::unique_ptr<detail::Factorization> factorization =
      detail::makeFactorization(detail::resolveLinearSolver(options.linear_solver, Mode::Linear));
  factorization->analyze(free_layout.num_free, free_layout.pairs, 3);
  std::vector<Eigen::Vector3d> g0(n);
  std::vector<double> mu_up = mu;
  for (int i = 0; i < n; ++i) g0[i] = R[i].transpose() * Eigen::Vector3d::UnitZ(), mu_up[i] *= gnss.tilt_prior_weight;
  const std::vector<Eigen::Vector3d> g = solveUpAxes(graph, free_layout, g0, mu_up, *factorization);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d up = R[i] * g[i];
    if (up.norm() > 0.5)
      R[i] = Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R[i];
  }
  result.stages.push_back({"gnss: up axes (roll, pitch)", watch.lap()});
  p = solvePositions(graph, free_layout, R, fixes, gnss.lever_arm, any_altitude, p[0].z(), *factorization);
  result.stages.push_back({"gnss: positions with the frames fixed", watch.lap()});
}

}  // namespace

SolveResult solveWithGnss(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const SolveOptions& options,
                          const GnssOptions& gnss) {
  SolveResult result;
  Stopwatch watch;
  if (static_cast<int>(fixes.size()) < gnss.min_fixes) {
    result.message = "only " + std::to_string(fixes.size()) + " usable GNSS fixes (at least " +
                     std::to_string(gnss.min_fixes) + " needed)";
    return result;
  }
  detail::prepareFactorizations();
  const GraphCheck check = checkGraph(graph, 0);
  if (!check.ok) {
    result.message = check.message;
    return result;
  }
  bool any_altitude = false;
  for (const GnssFix& f : fixes) any_altitude = any_altitude || f.has_altitude;
  const int n = graph.numNodes();
  try {
    auto frames = [&](const std::vector<Eigen::Matrix<double, 4, 3>>& X) {
      std::vector<Eigen::Matrix3d> R(n);
      for (int i = 0; i < n; ++i) R[i] = projectToRotation(X[i].bottomRows(3).transpose());
      return R;
    };
    // (1) The graph's own shape: the linear mode, anchored at node 0, in the input frame.
    std::vector<StageTime> inner;
    const detail::StageSolution local = detail::solveLinear(graph, 0, options, inner);
    result.stages.push_back({"gnss: linear solve in the graph's frame", watch.lap()});
    // (2) Rigid alignment of the antenna positions onto the fixes (yaw and horizontal offset only
    // when no fix has an altitude: the graph's vertical is then taken as up).
    std::vector<Eigen::Vector3d> antenna;
    for (const GnssFix& f : fixes) antenna.push_back(local.T_anchor_node[f.node] * gnss.lever_arm);
    const Eigen::Isometry3d T_enu_local = alignToFixes(antenna, fixes);
    std::vector<Eigen::Matrix3d> R1(n);
    for (int i = 0; i < n; ++i) R1[i] = T_enu_local.linear() * local.T_anchor_node[i].linear();
    result.stages.push_back({"gnss: alignment to the fixes", watch.lap()});
    // (3) The joint system in ENU with the fixes and a prior tying each frame to its aligned
    // rotation: the prior gives every axis a scale (the rotation rows alone are homogeneous), the
    // fixes and the translation rows correct the drift.
    const std::vector<double> mu = detail::framePull(graph);
    std::vector<EdgeNormal> edge_normals(graph.numEdges());
    for (int e = 0; e < graph.numEdges(); ++e)
      edge_normals[e] = detail::jointEdgeNormal(graph.edges()[e], detail::rotationRows(graph.edges()[e].information));
    // Each round re-centres the prior on the last projection, so its pull towards the drifted
    // aligned rotations fades (the weight and rounds: docs/benchmarks.md, GNSS).
    std::vector<Eigen::Matrix3d> R2 = R1;
    std::vector<Eigen::Matrix<double, 4, 3>> X2;
    for (const auto& [weight, rounds] :
         {std::pair{gnss.warm_prior_weight, gnss.warm_rounds}, std::pair{gnss.frame_prior_weight, gnss.rounds}}) {
      if (rounds <= 0) continue;
      std::vector<double> mu_w = mu;
      for (double& v : mu_w) v *= weight;
      JointEnuSystem joint(graph, edge_normals, fixes, gnss, std::move(mu_w), any_altitude, options.linear_solver);
      for (int round = 0; round < rounds; ++round) {
        X2 = joint.solve(R2);
        R2 = frames(X2);
      }
    }
    if (X2.empty()) throw std::invalid_argument("GNSS fusion needs at least one joint round");
    result.stages.push_back({"gnss: joint solves in ENU with the fixes", watch.lap()});
    std::vector<Eigen::Vector3d> p(n);
    for (int i = 0; i < n; ++i) p[i] = X2[i].row(0).transpose();
    if (gnss.tilt_prior_weight > 0) uprightFrames(graph, fixes, options, gnss, mu, any_altitude, R2, p, result, watch);
    std::vector<Eigen::Isometry3d> T(n);
    for (int i = 0; i < n; ++i) T[i] = makeIsometry(R2[i], p[i]);
    result.objective_initial = objective(graph, graph.poses());
    result.objective_linear = objective(graph, T);
    result.objective_final = result.objective_linear;
    result.status = SolveStatus::Ok;
    detail::refineInto(result, graph, -1, T, options, {&fixes, gnss.lever_arm}, nullptr, watch,
                       "refine: Gauss-Newton on SE(3) with fixes");
    if (!detail::allFinite(T))
      throw std::runtime_error("GNSS fusion produced non-finite poses (measurements or fixes out of range)");
    result.T_world_node = T;
  } catch (const std::exception& e) {
    result.status = SolveStatus::Failed;
    result.message = e.what();
  }
  return result;
}

}  // namespace barymap::backend
