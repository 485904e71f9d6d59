// Back end: the paper's method, as written (sections 3, 5.1 and 7).
//
//  1. Every edge T_ij gives the 8 barycentric equations (1)-(8), from signed volumes, each with the
//     edge's one variance sigma_ij^2 (section 3.3).
//  2. Node 1 (the anchor) is fixed at p_1 = 0 with virtual nodes p_1k = rho e_k; the weighted least
//     squares A_sub p_sub = b_sub is solved by a sparse Cholesky (CHOLMOD by default). As A = A_s (x) I_3, the 4n x 4n
//     scalar system is factored once and solved for the x, y and z right-hand sides.
//  3. Every coordinate is affine in rho, p = rho alpha + beta (beta = 0 here, as p_1 = 0); rho
//     minimises the quartic J1 + J2 (Process 2).
//  4. Each node's rotation comes from SVD over its neighbours and its virtual nodes (Process 4).
#include "anchored_layout.hpp"
#include "frames.hpp"
#include "paper/barycentric.hpp"
#include "paper/scale.hpp"
#include "sparse/factorization.hpp"
#include "stages.hpp"

namespace barymap::backend::detail {

StageSolution solvePaper(const PoseGraph& graph, int anchor, LinearSolverType linear_solver,
                         std::vector<StageTime>& stages) {
  Stopwatch watch;
  const AnchoredLayout layout(graph, anchor);
  BlockSystem system(4, layout.num_free, layout.pairs, 3);
  // Anchor values for rho = 1, one column per coordinate: p_1 = 0, p_1k = e_k.
  Eigen::MatrixXd x_anchor = Eigen::MatrixXd::Zero(4, 3);
  x_anchor.bottomRows(3).setIdentity();
  const Eigen::MatrixXd g = Eigen::MatrixXd::Zero(8, 3);
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const double w = 1.0 / edge.scalarVariance();
    Eigen::Matrix<double, 8, 8> G = Eigen::Matrix<double, 8, 8>::Zero();
    for (const BarycentricEquation& eq : edgeEquations(edge.T_from_to, true)) {
      Eigen::Matrix<double, 8, 1> a;
      a << eq.on_i, eq.on_j;
      G.noalias() += w * a * a.transpose();
    }
    addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, x_anchor);
  }
  stages.push_back({"paper: assemble A_sub (4n scalar)", watch.lap()});

  const LinearSolverType type = resolveLinearSolver(linear_solver, Mode::Paper);
  const std::unique_ptr<Factorization> factorization = makeFactorization(type);
  factorization->analyze(layout.num_free, layout.pairs, 4);
  const Eigen::MatrixXd X = factorAndSolve(*factorization, system, "paper mode");
  stages.push_back({std::string("paper: ") + toString(type) + " factor + 3 solves", watch.lap()});

  // alpha: the rho-coefficient of the 4 points of every node (rows: point, cols: coordinate).
  auto point = [&](int node, int k) -> Eigen::Vector3d {
    const int f = layout.free_of_node[node];
    return f < 0 ? Eigen::Vector3d(x_anchor.row(k).transpose()) : Eigen::Vector3d(X.row(4 * f + k).transpose());
  };
  Quartic J;
  const Eigen::Vector3d beta = Eigen::Vector3d::Zero();
  for (int i = 0; i < graph.numNodes(); ++i)
    for (int k = 1; k < 4; ++k) J.addSquaredLengthError(point(i, k) - point(i, 0), beta, 1.0);
  for (const Edge& edge : graph.edges())
    J.addSquaredLengthError(point(edge.from, 0) - point(edge.to, 0), beta, edge.T_from_to.translation().norm());
  const ScaleChoice scale = minimiseQuartic(J);
  StageSolution out;
  out.rho = scale.ok ? scale.rho : 1.0;
  if (!scale.ok) out.warning = "paper mode: J1 + J2 has no positive minimum; rho = 1 used";
  stages.push_back({"paper: scale rho (quartic)", watch.lap()});

  // Process 4: H_i = P_i Q_i^T over neighbours and virtual nodes.
  std::vector<Eigen::Matrix3d> H(graph.numNodes(), Eigen::Matrix3d::Zero());
  for (const Edge& edge : graph.edges()) {
    const Eigen::Vector3d d = point(edge.to, 0) - point(edge.from, 0);
    const Eigen::Vector3d t = edge.T_from_to.translation();
    H[edge.from] += d * t.transpose();
    H[edge.to] += (-d) * (-(edge.T_from_to.linear().transpose() * t)).transpose();
  }
  out.T_anchor_node.resize(graph.numNodes());
  for (int i = 0; i < graph.numNodes(); ++i) {
    for (int k = 1; k < 4; ++k) H[i] += (point(i, k) - point(i, 0)) * Eigen::Vector3d::Unit(k - 1).transpose();
    const Eigen::Matrix3d R_world_node =
        i == anchor ? Eigen::Matrix3d::Identity() : Eigen::Matrix3d(rotationFromCrossCovariance(H[i]).transpose());
    out.T_anchor_node[i] = Eigen::Isometry3d::Identity();
    out.T_anchor_node[i].linear() = R_world_node;
    out.T_anchor_node[i].translation() = out.rho * point(i, 0);
  }
  stages.push_back({"paper: frames by SVD", watch.lap()});
  return out;
}

}  // namespace barymap::backend::detail
