// Back end: optional nonlinear polish, Gauss-Newton on SE(3) (--refine N).
//
// Residual r = Log(T_ij^-1 T_i^-1 T_j) with right perturbations T <- T Exp(xi):
//   dr/dxi_j = Jr^-1(r),  dr/dxi_i = -Jr^-1(r) Ad(T_j^-1 T_i),  Jr^-1(r) ~ I + ad(r) / 2.
// The 6n normal equations reuse the block assembly and the factorisation, analysed once. A step
// that does not lower the objective is halved (up to 8 times); the loop stops when the relative
// decrease falls below the tolerance. Once a step lowers the objective by less than 1 %, the next
// is a chord step: the factorisation is kept and only the gradient is assembled at the new poses
// (near the optimum the Hessian barely changes); a chord step that needs halving makes the next
// step a full one again. Residuals are kept from the line search that accepted the poses.
#include "anchored_layout.hpp"
#include "sparse/factorization.hpp"
#include "stages.hpp"

#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>

namespace barymap::backend::detail {

namespace {
Matrix6d inverseRightJacobianApprox(const Vector6d& r) {
  Matrix6d ad = Matrix6d::Zero();
  ad.topLeftCorner<3, 3>() = skew(r.tail<3>());
  ad.topRightCorner<3, 3>() = skew(r.head<3>());
  ad.bottomRightCorner<3, 3>() = skew(r.tail<3>());
  return Matrix6d::Identity() + 0.5 * ad;
}
// GNSS fix residual r = p_i + R_i l - g_i, weighed by diag(1/sh^2, 1/sh^2, 1/sv^2) (no z row
// without altitude); with T <- T Exp([dt; dtheta]): dr = R dt - R [l]x dtheta.
Eigen::Vector3d fixWeights(const GnssFix& f) {
  return Eigen::Vector3d(1.0 / (f.sigma_h * f.sigma_h), 1.0 / (f.sigma_h * f.sigma_h),
                         f.has_altitude ? 1.0 / (f.sigma_v * f.sigma_v) : 0.0);
}

double fixCost(const RefineFixes& unary, const std::vector<Eigen::Isometry3d>& poses) {
  double c = 0.0;
  if (!unary.fixes) return c;
  for (const GnssFix& f : *unary.fixes) {
    const Eigen::Vector3d r = poses[f.node] * unary.lever_arm - f.enu;
    c += 0.5 * r.dot(fixWeights(f).cwiseProduct(r));
  }
  return c;
}

// The edges' normal equations at T (with `chord`, the gradient only: the factorisation is kept).
void addEdgeNormals(BlockSystem& system, const AnchoredLayout& layout, const PoseGraph& graph,
                    const std::vector<Vector6d>& residuals, const std::vector<Eigen::Isometry3d>& T, bool chord) {
  const Eigen::MatrixXd x_anchor = Eigen::MatrixXd::Zero(6, 1);
  Eigen::MatrixXd G(12, 12), g(12, 1);
  Eigen::Matrix<double, 6, 12> J;
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const Vector6d& r = residuals[e];
    const Matrix6d Jinv = inverseRightJacobianApprox(r);
    J.leftCols<6>() = -Jinv * adjoint(T[edge.to].inverse() * T[edge.from]);
    J.rightCols<6>() = Jinv;
    const Eigen::Matrix<double, 12, 6> JtW = J.transpose() * edge.information;
    g.noalias() = -JtW * r;
    if (chord) {
      const int fi = layout.free_of_node[edge.from], fj = layout.free_of_node[edge.to];
      if (fi >= 0) system.rhs(fi) += g.topRows(6);
      if (fj >= 0) system.rhs(fj) += g.bottomRows(6);
      continue;
    }
    G.noalias() = JtW * J;
    addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, x_anchor);
  }
}

void addFixNormals(BlockSystem& system, const AnchoredLayout& layout, const RefineFixes& unary,
                   const std::vector<Eigen::Isometry3d>& T, bool chord) {
  if (!unary.fixes) return;
  const Eigen::Vector3d& lever = unary.lever_arm;
  for (const GnssFix& f : *unary.fixes) {
    const int fi = layout.free_of_node[f.node];
    if (fi < 0) continue;
    const Eigen::Matrix3d R = T[f.node].linear();
    Eigen::Matrix<double, 3, 6> Jf;
    Jf << R, -R * skew(lever);
    const Eigen::Vector3d r = T[f.node] * lever - f.enu;
    const Eigen::Matrix<double, 6, 3> JtW = Jf.transpose() * fixWeights(f).asDiagonal();
    if (!chord) system.addDiagonal(fi, JtW * Jf);
    system.rhs(fi) -= JtW * r;
  }
}

}  // namespace

RefineOutcome refineGaussNewton(const PoseGraph& graph, int anchor, std::vector<Eigen::Isometry3d>& T,
                                int max_iterations, double relative_tolerance, LinearSolverType linear_solver,
                                const RefineFixes& unary, std::unique_ptr<Factorization> factorization) {
  RefineOutcome outcome;
  if (max_iterations <= 0) return outcome;
  // Residuals of the current poses, kept from the line search that accepted them.
  std::vector<Vector6d> residuals(graph.numEdges()), trial_residuals(graph.numEdges());
  auto evaluate = [&](const std::vector<Eigen::Isometry3d>& poses, std::vector<Vector6d>& r, double& edge_cost) {
    edge_cost = 0.0;
    for (int e = 0; e < graph.numEdges(); ++e) {
      const Edge& edge = graph.edges()[e];
      r[e] = edgeResidual(edge, poses[edge.from], poses[edge.to]);
      edge_cost += 0.5 * r[e].dot(edge.information * r[e]);
    }
    return edge_cost + fixCost(unary, poses);
  };
  const AnchoredLayout layout(graph, anchor);
  if (!factorization) {
    factorization = makeFactorization(resolveLinearSolver(linear_solver, Mode::Linear));
    factorization->analyze(layout.num_free, layout.pairs, 6);
  }
  BlockSystem system(6, layout.num_free, layout.pairs, 1);
  double edge_cost = 0.0, trial_edge_cost = 0.0;
  double cost = evaluate(T, residuals, edge_cost);
  bool chord = false;  // reuse the last factorisation for this step
  for (int it = 0; it < max_iterations; ++it) {
    system.setZero();
    addEdgeNormals(system, layout, graph, residuals, T, chord);
    addFixNormals(system, layout, unary, T, chord);
    const Eigen::MatrixXd delta =
        chord ? factorization->solve(system.rhs()) : factorAndSolve(*factorization, system, "refinement");
    double step = 1.0;
    std::vector<Eigen::Isometry3d> trial(T.size());
    double trial_cost = cost;
    for (int halving = 0; halving < 8; ++halving, step *= 0.5) {
      for (int i = 0; i < graph.numNodes(); ++i) {
        const int f = layout.free_of_node[i];
        trial[i] = f < 0 ? T[i] : T[i] * expSE3(step * delta.block<6, 1>(6 * f, 0));
      }
      trial_cost = evaluate(trial, trial_residuals, trial_edge_cost);
      if (trial_cost <= cost) break;
    }
    ++outcome.iterations;
    if (!(trial_cost <= cost)) {
      if (chord) {  // the kept factorisation no longer serves: a full step next
        chord = false;
        continue;
      }
      outcome.converged = true;  // no step lowers the objective: at the optimum numerically
      break;
    }

    const double decrease = cost - trial_cost;
    // Chord steps once the steps are small: after a large step the Hessian changes too much
    // (docs/design.md, refinement).
    chord = step == 1.0 && decrease <= 0.01 * cost;
    T.swap(trial);
    residuals.swap(trial_residuals);
    cost = trial_cost;
    edge_cost = trial_edge_cost;
    if (decrease <= relative_tolerance * std::max(cost, 1e-300)) {
      outcome.converged = true;
      break;
    }
  }
  outcome.objective = edge_cost;
  return outcome;
}

void refineInto(SolveResult& result, const PoseGraph& graph, int anchor, std::vector<Eigen::Isometry3d>& T,
                const SolveOptions& options, const RefineFixes& fixes, std::unique_ptr<Factorization> factorization,
                Stopwatch& watch, const char* stage) {
  if (options.refine_iterations <= 0) return;
  const RefineOutcome refined =
      refineGaussNewton(graph, anchor, T, options.refine_iterations, options.refine_relative_tolerance,
                        options.linear_solver, fixes, std::move(factorization));
  result.refine_iterations_done = refined.iterations;
  result.refine_converged = refined.converged;
  result.objective_final = refined.iterations > 0 ? refined.objective : result.objective_final;
  if (!refined.converged) {
    result.status = SolveStatus::NotConverged;
    result.message = "refinement stopped after " + std::to_string(refined.iterations) + " iterations before converging";
  }
  result.stages.push_back({stage, watch.lap()});
}

}  // namespace barymap::backend::detail
