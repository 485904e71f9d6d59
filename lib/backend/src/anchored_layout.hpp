// Back end (internal): the unknowns of a solve with one anchored node (or none), and the helper
// that adds an edge's normal-equation block with the anchor's known values moved to the
// right-hand side.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include "sparse/block_system.hpp"

#include <vector>

namespace barymap::backend::detail {

struct AnchoredLayout {
  int anchor = 0;
  int num_free = 0;
  std::vector<int> free_of_node;           // -1 for the anchor
  std::vector<std::pair<int, int>> pairs;  // one per edge between two free nodes
  std::vector<int> pair_of_edge;           // -1 when the edge touches the anchor

  AnchoredLayout(const PoseGraph& graph, int anchor_index);
};

// Adds the normal-equation contribution of one edge: G (2B x 2B) over [block of `from`; block of
// `to`] and g (2B x cols), the linear term. Known anchor values x_anchor (B x cols) move to the
// right-hand side. (A template so that fixed-size blocks are passed without copies.)
template <class DG, class Dg, class Dx>
void addEdgeNormal(BlockSystem& system, const AnchoredLayout& layout, int edge_index, int from, int to,
                   const Eigen::MatrixBase<DG>& G, const Eigen::MatrixBase<Dg>& g,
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

}  // namespace barymap::backend::detail
