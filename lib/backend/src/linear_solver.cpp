// Back end: the accurate linear default (--mode linear).
//
// The paper's unknowns and equations, in three information-weighted linear least-squares solves
// (docs/design.md derives each and says why the one-shot joint solve is not enough):
//  1. frames: the rotational barycentric rows, (2)-(4) minus (1): M_j v = M_i R_ij v for virtual
//     nodes along the eigenvectors of the edge's rotation information; anchor M_1 = I; each free
//     frame M_i projected onto SO(3);
//  2. joint: the paper's joint system over (p_i, M_i): equation (1)'s rows p_j - p_i - M_i t_ij,
//     the rotation rows, and a prior tying M_i to stage 1's rotation (it stops the frames
//     shrinking away from the anchor); projected again, optionally re-centred and solved again;
//  3. positions with the frames fixed: p_j - p_i = R_i t_ij, weighted by R_i Omega_t R_i^T.
// Each system is A_s (x) I_3: factored once and solved for the x, y and z right-hand sides.
// No step iterates.
#include "anchored_layout.hpp"
#include "edge_normals.hpp"
#include "frames.hpp"
#include "sparse/factorization.hpp"
#include "stages.hpp"

#include <memory>
#include <stdexcept>

namespace barymap::backend::detail {

namespace {

// Rows row..row+2 of a solution hold a free frame's axes m_x, m_y, m_z; columns the x, y, z
// coordinates.
Eigen::Matrix3d freeFrame(const Eigen::MatrixXd& X, int row) { return X.block(row, 0, 3, 3).transpose(); }

// The free frames of a solution with `block` rows per node, frame rows from `first`, projected
// onto SO(3) (the anchor keeps the identity).
std::vector<Eigen::Matrix3d> projectFrames(const AnchoredLayout& layout, const Eigen::MatrixXd& X, int block,
                                           int first) {
  std::vector<Eigen::Matrix3d> R(layout.free_of_node.size(), Eigen::Matrix3d::Identity());
  for (size_t i = 0; i < R.size(); ++i) {
    const int f = layout.free_of_node[i];
    if (f >= 0) R[i] = projectToRotation(freeFrame(X, block * f + first));
  }
  return R;
}

bool isotropic(const Eigen::Matrix3d& W) {
  return (W - W.trace() / 3.0 * Eigen::Matrix3d::Identity()).norm() <= 1e-12 * W.norm();
}

// Stage 3's matrix when every translation information is isotropic (tau I): the weights
// R_i tau I R_i^T stay tau I, so it is the scalar Laplacian of the weights tau, independent of
// the frames.
void assembleLaplacian(const PoseGraph& graph, const AnchoredLayout& layout, BlockSystem& system) {
  const Eigen::MatrixXd none(1, 0), g(2, 0);  // no right-hand side
  Eigen::Matrix2d G;
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const double tau = translationWeight(edge);
    G << tau, -tau, -tau, tau;
    addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, none);
  }
}

// Stage 3's right-hand side on the Laplacian: sum over edges of tau (R_i t_ij) into j, minus into
// i; accumulated as two partial sums over the halves of the edges (one level of pairwise
// summation), one row per free node.
Eigen::MatrixXd laplacianRhs(const PoseGraph& graph, const AnchoredLayout& layout,
                             const std::vector<Eigen::Matrix3d>& R) {
  std::vector<Eigen::Vector3d> half[2];
  const int mid = graph.numEdges() / 2;
  for (int part = 0; part < 2; ++part) {
    std::vector<Eigen::Vector3d>& b = half[part];
    b.assign(layout.num_free, Eigen::Vector3d::Zero());
    for (int e = part == 0 ? 0 : mid; e < (part == 0 ? mid : graph.numEdges()); ++e) {
      const Edge& edge = graph.edges()[e];
      const Eigen::Vector3d d = translationWeight(edge) * (R[edge.from] * edge.T_from_to.translation());
      const int fi = layout.free_of_node[edge.from], fj = layout.free_of_node[edge.to];
      if (fi >= 0) b[fi] -= d;
      if (fj >= 0) b[fj] += d;
    }
  }
  Eigen::MatrixXd rhs(layout.num_free, 3);
  for (int f = 0; f < layout.num_free; ++f) rhs.row(f) = (half[0][f] + half[1][f]).transpose();
  return rhs;
}

}  // namespace

StageSolution solveLinear(const PoseGraph& graph, int anchor, const SolveOptions& options,
                          std::vector<StageTime>& stages) {
  Stopwatch watch;
  const AnchoredLayout layout(graph, anchor);
  const int n = graph.numNodes();
  // One analysis of the block pattern serves every stage (block sizes 3, 4 and 1).
  const std::unique_ptr<Factorization> factorization =
      makeFactorization(resolveLinearSolver(options.linear_solver, Mode::Linear));
  factorization->analyze(layout.num_free, layout.pairs, 4);

  // Stages 1 and 2's matrices, in one pass over the edges (each edge's rotation rows serve both).
  // Stage 1: the rotational rows; anchor M_1 = I. Stage 2: the joint rows; anchor p_1 = 0, M_1 = I.
  bool translation_isotropic = true;
  BlockSystem system1(3, layout.num_free, layout.pairs, 3);
  BlockSystem system2(4, layout.num_free, layout.pairs, 3);
  {
    const Eigen::Matrix3d x_anchor1 = Eigen::Matrix3d::Identity();
    const Eigen::Matrix<double, 6, 3> g1 = Eigen::Matrix<double, 6, 3>::Zero();
    Eigen::Matrix<double, 4, 3> x_anchor2 = Eigen::Matrix<double, 4, 3>::Zero();
    x_anchor2.bottomRows<3>().setIdentity();
    const Eigen::Matrix<double, 8, 3> g2 = Eigen::Matrix<double, 8, 3>::Zero();
    for (int e = 0; e < graph.numEdges(); ++e) {
      const Edge& edge = graph.edges()[e];
      translation_isotropic = translation_isotropic && isotropic(edge.information.topLeftCorner<3, 3>());
      const Eigen::Matrix<double, 6, 6> Gr =
          rotationEdgeNormal(edge.T_from_to.linear(), rotationRows(edge.information));
      addEdgeNormal(system1, layout, e, edge.from, edge.to, Gr, g1, x_anchor1);
      addEdgeNormal(system2, layout, e, edge.from, edge.to, jointEdgeNormal(edge, Gr), g2, x_anchor2);
    }
  }
  // Stage 2's prior M_i = R_i, weighted mu_i: frame_prior_weight times the pull of the node's own
  // translation rows (unitless, the same on graphs of any scale or information level).
  const std::vector<double> frame_pull = framePull(graph);
  std::vector<double> mu(n, 0.0);
  {
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    for (int i = 0; i < n; ++i) {
      const int f = layout.free_of_node[i];
      if (f < 0) continue;
      mu[i] = options.frame_prior_weight * frame_pull[i];
      P.bottomRightCorner<3, 3>() = mu[i] * Eigen::Matrix3d::Identity();
      system2.addDiagonal(f, P);
    }
  }
  // ---- Stage 1: frames.
  if (!factorization->factorize(system1))
    throw std::runtime_error(factorizationFailure("linear mode, stage 1 (frames)", factorization->error()));
  // Stage 3's matrix when it is the Laplacian is known already: factored later, while stage 1's
  // solve and stage 2 run.
  std::unique_ptr<Factorization> laplacian;
  if (translation_isotropic) {
    laplacian = factorization->sharingAnalysis();
    laplacian->factorizeLater(
        1, [&](BlockSystem& system) { assembleLaplacian(graph, layout, system); }, "linear mode, stage 3 (positions)");
  }
  std::vector<Eigen::Matrix3d> R1 = projectFrames(layout, factorization->solve(system1.rhs()), 3, 0);
  stages.push_back({"linear: stage 1 frames (3n scalar)", watch.lap()});

  // ---- Stage 2: the joint solve, the frames pulled towards stage 1's; with more rounds, the
  // prior re-centred on the previous round's frames and solved again with the same factor.
  std::vector<Eigen::Matrix3d> R2(n, Eigen::Matrix3d::Identity());
  if (!factorization->factorize(system2))
    throw std::runtime_error(factorizationFailure("linear mode, stage 2 (joint)", factorization->error()));
  for (int round = 0; round < options.frame_prior_rounds; ++round) {
    if (round > 0) R1 = R2;  // the prior's new centre
    Eigen::MatrixXd rhs = system2.rhs();
    for (int i = 0; i < n; ++i) {
      const int f = layout.free_of_node[i];
      if (f >= 0) rhs.middleRows(4 * f + 1, 3) += mu[i] * R1[i].transpose();
    }
    R2 = projectFrames(layout, factorization->solve(rhs), 4, 1);
  }
  stages.push_back({"linear: stage 2 joint (4n scalar)", watch.lap()});

  // ---- Stage 3: positions with the frames fixed.
  Eigen::MatrixXd X;
  if (laplacian) {
    X = laplacian->solve(laplacianRhs(graph, layout, R2));
  } else {
    BlockSystem system3(3, layout.num_free, layout.pairs, 1);
    addRotatedPositionRows(graph, layout, R2, system3);
    X = factorAndSolve(*factorization, system3, "linear mode, stage 3 (positions)");
  }
  StageSolution out;
  out.T_anchor_node.assign(n, Eigen::Isometry3d::Identity());
  for (int i = 0; i < n; ++i) {
    const int f = layout.free_of_node[i];
    out.T_anchor_node[i].linear() = R2[i];
    if (f < 0) continue;
    out.T_anchor_node[i].translation() =
        laplacian ? Eigen::Vector3d(X.row(f).transpose()) : Eigen::Vector3d(X.block<3, 1>(3 * f, 0));
  }
  out.factorization = factorization->sharingAnalysis();  // refinement factors the same pattern
  stages.push_back({"linear: stage 3 positions", watch.lap()});
  return out;
}

}  // namespace barymap::backend::detail
