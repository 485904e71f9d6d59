// Back end (internal): the unknowns of a solve with one anchored node, and the helper that adds
// an edge's normal-equation block with the anchor's known values moved to the right-hand side.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include "block_system.hpp"

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

namespace barymap::detail {

struct AnchoredLayout {
  int anchor = 0;
  int num_free = 0;
  std::vector<int> free_of_node;              // -1 for the anchor
  std::vector<std::pair<int, int>> pairs;     // one per edge between two free nodes
  std::vector<int> pair_of_edge;              // -1 when the edge touches the anchor

  AnchoredLayout(const PoseGraph& graph, int anchor_index);
};

// Adds the normal-equation contribution of one edge: G (2B x 2B) over [block of `from`; block of
// `to`] and g (2B x cols), the linear term. Known anchor values x_anchor (B x cols) move to the
// right-hand side. (A template so that fixed-size blocks are passed without copies.)
template <class DG, class Dg, class Dx>
void addEdgeNormal(BlockSystem& system, const AnchoredLayout& layout, int edge_index, int from,
                   int to, const Eigen::MatrixBase<DG>& G, const Eigen::MatrixBase<Dg>& g,
                   const Eigen::MatrixBase<Dx>& x_anchor) {
  const int B = system.blockSize();
  const int fi = layout.free_of_node[from], fj = layout.free_of_node[to];
  if (fi >= 0 && fj >= 0) {
    system.addDiagonal(fi, G.topLeftCorner(B, B));
    system.addDiagonal(fj, G.bottomRightCorner(B, B));
    system.addPair(layout.pair_of_edge[edge_index], G.topRightCorner(B, B));
    system.rhs(fi) += g.topRows(B);
    system.rhs(fj) += g.bottomRows(B);
  } else if (fi >= 0) {  // `to` is the anchor
    system.addDiagonal(fi, G.topLeftCorner(B, B));
    system.rhs(fi) += g.topRows(B) - G.topRightCorner(B, B) * x_anchor;
  } else if (fj >= 0) {  // `from` is the anchor
    system.addDiagonal(fj, G.bottomRightCorner(B, B));
    system.rhs(fj) += g.bottomRows(B) - G.bottomLeftCorner(B, B) * x_anchor;
  }
}

// The rotational barycentric rows of an edge: virtual nodes along the eigenvectors v_k of its
// rotation information Omega_R, with weights w_k = (sum lambda) / 2 - lambda_k (floored), so that
// sum_k w_k |(M_j - M_i R_ij) v_k|^2 = theta^T Omega_R theta to first order (linear_solver.cpp).
// The rows enter the normal equations only through their weight matrix
// W = sum_k w_k v_k v_k^T = tr(Omega_R) / 2 I - Omega_R when no floor binds (no eigenvalue
// decomposition then); the normal blocks of the pair (M_i, M_j) are [R W R^T, -R W; -W R^T, W].
struct RotationRows {
  Eigen::Matrix3d W;  // in the frame of node j
};
RotationRows rotationRows(const Matrix6d& information);

// The 6 x 6 normal block of an edge's rotation rows over (M_i, M_j), one coordinate row.
Eigen::Matrix<double, 6, 6> rotationEdgeNormal(const Eigen::Matrix3d& R_ij, const RotationRows& rot);

// The weight of an edge's translation rows: its mean translation information, tau = tr(Omega_t) / 3.
inline double translationWeight(const Edge& edge) {
  return edge.information.topLeftCorner<3, 3>().trace() / 3.0;
}

// The joint system's rows of one edge over [p_i, m_ix, m_iy, m_iz, p_j, m_jx, m_jy, m_jz]:
// the translation row p_j - p_i - M_i t_ij (weight: mean translation information) and the three
// rotation rows. Returns the 8 x 8 normal block.
Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const RotationRows& rot);
// The same from the edge's rotation normal block (rotationEdgeNormal), when that is at hand.
Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const Eigen::Matrix<double, 6, 6>& rotation_normal);

// Per node, the pull its translation rows exert on its free frame: sum over its edges of
// tau |t_ij|^2 (tau the mean translation information). The frame priors are weighed relative to it.
std::vector<double> framePull(const PoseGraph& graph);

// Factors and solves (with a BlockCholesky or the CHOLMOD SparseCholesky), throwing
// std::runtime_error with `what` in the message on failure.
template <class Factorization>
Eigen::MatrixXd factorAndSolve(Factorization& factorization, const BlockSystem& system,
                               const std::string& what) {
  if (!factorization.factorize(system)) {
    throw std::runtime_error(what + ": " + factorization.error() +
                             "; the graph does not constrain every node");
  }
  return factorization.solve(system.rhs());
}

// Wall-clock stopwatch for stage timings.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - start_).count();
    start_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace barymap::detail
