// Back end: the accurate linear default (--mode linear).
//
// The paper's one-shot joint solve lets the free frames M_i = [p_ix - p_i, p_iy - p_i, p_iz - p_i]
// shrink away from the anchor, so the map's scale drifts locally and no single rho undoes it
// (design/backend-notes.md). This solver keeps the paper's unknowns and equations but splits the
// work into three linear least-squares solves, each information weighted:
//
//  Stage 1, frames. The rotational part of the barycentric equations: subtracting (1) from (2)-(4)
//    gives M_j v = M_i R_ij v for the virtual nodes along any unit direction v. Taking v along the
//    eigenvectors v_k of the edge's rotation information Omega_R = sum_k w'_k v_k v_k^T, with row
//    weights w_k = (sum_m w'_m) / 2 - w'_k, reproduces 0.5 theta^T Omega_R theta to first order
//    (|(M_j - M_i R_ij) v|^2 = |theta x v|^2 when M are rotations), so the anisotropy of real
//    information matrices is kept. A negative w_k (a strongly flat Omega_R) is clamped at a small
//    floor. The rows enter the normal equations only through W = sum_k w_k v_k v_k^T, which is
//    tr(Omega_R) / 2 I - Omega_R unless a weight is clamped (anchored_layout.hpp). Anchor:
//    M_1 = I. The 3n scalar system is factored once for the x, y, z columns. Each M_i is
//    projected onto SO(3) (its polar factor, projectToRotation): R1_i.
//  Stage 2, joint. The paper's joint system over (p_i, M_i): translation rows p_j - p_i - M_i t_ij
//    (equation (1), weight tau = mean translation information), the rotation rows of stage 1, and
//    a prior M_i = R1_i. The prior stops the shrinking; the translation rows pull the frames
//    towards what the positions say. Its weight is frame_prior_weight * sum over the node's edges
//    of tau |t_ij|^2, the pull the translation rows themselves exert on M_i, so it is unitless
//    and the same on graphs of any scale or information level. Measured (0.5 chi2 / optimum):
//    0.01 -> sphere2500 1.086, garage 1.077; 0.015 -> 1.089, 1.069; 0.05 -> 1.100, 1.055;
//    0.1 -> 1.110, 1.055; weaker priors favour sphere2500, stronger ones parking-garage.
//    4n scalar system, x, y, z columns. Frames projected onto SO(3): R_i. With
//    frame_prior_rounds > 1 the prior is re-centred on R_i and the system solved again with the
//    same factorisation (a fixed-point iteration: sphere2500 1.089 -> 1.065 -> 1.057 at 1/2/3
//    rounds, mrob_sphere 1.44 -> 1.21 -> 1.14; parking-garage stays at 1.07).
//  Stage 3, positions. With the frames fixed the translation residuals are linear in p:
//    p_j - p_i = R_i t_ij, weighted by the full 3x3 translation information rotated into the world,
//    R_i Omega_t R_i^T (a 3n system; n scalar with 3 right-hand sides when it is isotropic).
//
// No step iterates: three factorisations, each solved once.
#include "anchored_layout.hpp"
#include "block_cholesky.hpp"
#include "solvers.hpp"
#include "threads.hpp"

#include <barymap/backend/frames.hpp>

#include <memory>
#include <stdexcept>


namespace barymap::detail {

StageSolution solveLinear(const PoseGraph& graph, int anchor, double frame_prior_weight,
                          int frame_prior_rounds, std::vector<StageTime>& stages,
                          const std::function<void()>& background) {
  Stopwatch watch;
  const AnchoredLayout layout(graph, anchor);
  const int n = graph.numNodes();
  // One symbolic analysis of the block pattern and one set of buffers serve all the stages. They
  // are prepared on the helper thread while this one assembles stages 1 and 2 (on sphere2500
  // ~1.5 ms each).
  struct Prepared {
    std::shared_ptr<const BlockSymbolic> symbolic;
    std::unique_ptr<BlockCholesky> cholesky;  // stages 1 and 2 (and 3 if not isotropic)
  } factorisations;
  std::unique_ptr<BlockCholesky> laplacian_factor;  // stage 3's when isotropic
  WaitOnExit join;  // the helper's tasks below use the locals above
  const std::shared_ptr<Ticket> prepared = join(post([&] {
    factorisations.symbolic =
        std::make_shared<const BlockSymbolic>(BlockSystem(1, layout.num_free, layout.pairs, 0));
    factorisations.cholesky = std::make_unique<BlockCholesky>(factorisations.symbolic);
    factorisations.cholesky->reserve(4);
  }));
  // Stages 1 and 2's systems, in one pass over the edges (each edge's rotation rows serve
  // both). When every translation information is isotropic (tau I) the weights R_i tau I R_i^T
  // of stage 3 stay tau I: its matrix is one scalar Laplacian, independent of the frames.
  // Stage 1: the rotational barycentric equations. Stage 2's matrix (its prior's right-hand side
  // needs stage 1's frames): the joint virtual-node system with a prior on the frames.
  bool isotropic = true;
  BlockSystem system1(3, layout.num_free, layout.pairs, 3);
  BlockSystem system2(4, layout.num_free, layout.pairs, 3);
  {
    const Eigen::Matrix3d x_anchor1 = Eigen::Matrix3d::Identity();
    const Eigen::Matrix<double, 6, 3> g1 = Eigen::Matrix<double, 6, 3>::Zero();
    Eigen::Matrix<double, 4, 3> x_anchor2 = Eigen::Matrix<double, 4, 3>::Zero();  // p_1 = 0, M_1 = I
    x_anchor2.bottomRows<3>().setIdentity();
    const Eigen::Matrix<double, 8, 3> g2 = Eigen::Matrix<double, 8, 3>::Zero();
    for (int e = 0; e < graph.numEdges(); ++e) {
      const Edge& edge = graph.edges()[e];
      const Eigen::Matrix3d W = edge.information.topLeftCorner<3, 3>();
      isotropic = isotropic && (W - W.trace() / 3.0 * Eigen::Matrix3d::Identity()).norm() <=
                                   1e-12 * W.norm();
      const Eigen::Matrix<double, 6, 6> Gr =
          rotationEdgeNormal(edge.T_from_to.linear(), rotationRows(edge.information));
      addEdgeNormal(system1, layout, e, edge.from, edge.to, Gr, g1, x_anchor1);
      addEdgeNormal(system2, layout, e, edge.from, edge.to, jointEdgeNormal(edge, Gr), g2, x_anchor2);
    }
  }
  const std::vector<double> frame_pull = framePull(graph);
  std::vector<double> mu(n, 0.0);
  {
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    for (int i = 0; i < n; ++i) {
      const int f = layout.free_of_node[i];
      if (f < 0) continue;
      mu[i] = frame_prior_weight * frame_pull[i];
      P.bottomRightCorner<3, 3>() = mu[i] * Eigen::Matrix3d::Identity();
      system2.addDiagonal(f, P);
    }
  }
  auto freeFrame = [](const Eigen::MatrixXd& X, int row) -> Eigen::Matrix3d {
    // Rows row..row+2 hold the axes m_x, m_y, m_z, columns the x, y, z coordinates.
    return X.block(row, 0, 3, 3).transpose();
  };
  prepared->wait();
  BlockCholesky& cholesky = *factorisations.cholesky;
  // Work for the helper when the factorisations leave it idle (their chains of large
  // separators): the caller's, and stage 3's matrix when isotropic, a scalar Laplacian
  // independent of the frames. If the helper has not started them when they are wanted, this
  // thread runs them.
  const std::shared_ptr<Ticket> background_done = background ? join(post(background, false)) : nullptr;
  const std::shared_ptr<Ticket> laplacian = !isotropic ? nullptr : join(post([&] {
    BlockSystem system(1, layout.num_free, layout.pairs, 0);
    const Eigen::MatrixXd none(1, 0), g(2, 0);  // no right-hand side here
    Eigen::Matrix2d G;
    for (int e = 0; e < graph.numEdges(); ++e) {
      const Edge& edge = graph.edges()[e];
      const double tau = translationWeight(edge);
      G << tau, -tau, -tau, tau;
      addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, none);
    }
    laplacian_factor = std::make_unique<BlockCholesky>(factorisations.symbolic);
    if (!laplacian_factor->factorize(system)) {
      throw std::runtime_error("linear mode, stage 3 (positions): " + laplacian_factor->error() +
                               "; the graph does not constrain every node");
    }
  }, false));

  // ---- Stage 1: frames.
  std::vector<Eigen::Matrix3d> R1(n, Eigen::Matrix3d::Identity());
  {
    const Eigen::MatrixXd X = factorAndSolve(cholesky, system1, "linear mode, stage 1 (frames)");
    forTwoHalves(n, 2048, [&](int, int begin, int end) {
      for (int i = begin; i < end; ++i) {
        const int f = layout.free_of_node[i];
        if (f >= 0) R1[i] = projectToRotation(freeFrame(X, 3 * f));
      }
    });
  }
  stages.push_back({"linear: stage 1 frames (3n scalar)", watch.lap()});

  // ---- Stage 2: the joint solve, the frames pulled towards stage 1's; with more rounds, the
  // prior re-centred on the previous round's frames and solved again with the same factor.
  std::vector<Eigen::Matrix3d> R2(n, Eigen::Matrix3d::Identity());
  {
    if (!cholesky.factorize(system2)) {
      throw std::runtime_error("linear mode, stage 2 (joint): " + cholesky.error() +
                               "; the graph does not constrain every node");
    }
    for (int round = 0; round < frame_prior_rounds; ++round) {
      if (round > 0) R1 = R2;  // the prior's new centre
      Eigen::MatrixXd rhs = system2.rhs();
      for (int i = 0; i < n; ++i) {
        const int f = layout.free_of_node[i];
        if (f >= 0) rhs.middleRows(4 * f + 1, 3) += mu[i] * R1[i].transpose();
      }
      const Eigen::MatrixXd X = cholesky.solve(rhs);
      forTwoHalves(n, 2048, [&](int, int begin, int end) {
        for (int i = begin; i < end; ++i) {
          const int f = layout.free_of_node[i];
          if (f >= 0) R2[i] = projectToRotation(freeFrame(X, 4 * f + 1));
        }
      });
    }
  }
  stages.push_back({"linear: stage 2 joint (4n scalar)", watch.lap()});

  // ---- Stage 3: positions with the frames fixed: p_j - p_i = R_i t_ij, weighted by
  // R_i Omega_t R_i^T (a 3n system; the prepared scalar Laplacian with x, y, z right-hand sides
  // when isotropic).
  StageSolution out;
  out.symbolic = factorisations.symbolic;  // refinement factors the same pattern
  out.T_anchor_node.assign(n, Eigen::Isometry3d::Identity());
  {
    Eigen::MatrixXd X;
    if (isotropic) {
      // The right-hand side by two halves of the edges, one per thread, summed in that order.
      std::vector<Eigen::Vector3d> half[2];
      forTwoHalves(graph.numEdges(), 2048, [&](int part, int begin, int end) {
        std::vector<Eigen::Vector3d>& b = half[part];
        b.assign(layout.num_free, Eigen::Vector3d::Zero());
        for (int e = begin; e < end; ++e) {
          const Edge& edge = graph.edges()[e];
          const Eigen::Vector3d d = translationWeight(edge) * (R2[edge.from] * edge.T_from_to.translation());
          const int fi = layout.free_of_node[edge.from], fj = layout.free_of_node[edge.to];
          if (fi >= 0) b[fi] -= d;
          if (fj >= 0) b[fj] += d;
        }
      });
      Eigen::MatrixXd rhs(layout.num_free, 3);
      for (int f = 0; f < layout.num_free; ++f) rhs.row(f) = (half[0][f] + half[1][f]).transpose();
      laplacian->wait();
      X = laplacian_factor->solve(rhs);
    } else {
      BlockSystem system(3, layout.num_free, layout.pairs, 1);
      const Eigen::Vector3d x_anchor = Eigen::Vector3d::Zero();
      Eigen::Matrix<double, 6, 6> G;
      Eigen::Matrix<double, 6, 1> g;
      for (int e = 0; e < graph.numEdges(); ++e) {
        const Edge& edge = graph.edges()[e];
        const Eigen::Matrix3d& Ri = R2[edge.from];
        const Eigen::Vector3d d = Ri * edge.T_from_to.translation();
        const Eigen::Matrix3d W = Ri * edge.information.topLeftCorner<3, 3>() * Ri.transpose();
        G << W, -W, -W, W;
        g << -W * d, W * d;
        addEdgeNormal(system, layout, e, edge.from, edge.to, G, g, x_anchor);
      }
      X = factorAndSolve(cholesky, system, "linear mode, stage 3 (positions)");
    }
    for (int i = 0; i < n; ++i) {
      const int f = layout.free_of_node[i];
      out.T_anchor_node[i].linear() = R2[i];
      if (f < 0) continue;
      out.T_anchor_node[i].translation() =
          isotropic ? Eigen::Vector3d(X.row(f).transpose()) : Eigen::Vector3d(X.block<3, 1>(3 * f, 0));
    }
  }
  if (background_done) background_done->wait();
  stages.push_back({"linear: stage 3 positions", watch.lap()});
  return out;
}

}  // namespace barymap::detail
