// Back end (internal): the anchored unknown layout.
#include "anchored_layout.hpp"

namespace barymap::backend::detail {

AnchoredLayout::AnchoredLayout(const PoseGraph& graph, int anchor_index) : anchor(anchor_index) {
  free_of_node.assign(graph.numNodes(), -1);
  for (int i = 0; i < graph.numNodes(); ++i)
    if (i != anchor) free_of_node[i] = num_free++;
  pair_of_edge.assign(graph.numEdges(), -1);
  for (int e = 0; e < graph.numEdges(); ++e) {
    const Edge& edge = graph.edges()[e];
    const int a = free_of_node[edge.from], b = free_of_node[edge.to];
    if (a >= 0 && b >= 0) {
      pair_of_edge[e] = static_cast<int>(pairs.size());
      pairs.emplace_back(a, b);
    }
  }
}

}  // namespace barymap::backend::detail
