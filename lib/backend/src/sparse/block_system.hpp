// Back end (internal): symmetric block-sparse normal equations N x = b, stored as the upper
// triangle in compressed columns (the layout CHOLMOD reads too). Every stage of every mode, and the
// Gauss-Newton refinement, assembles into this one structure.
//
// The pattern is fixed at construction from the list of block pairs that couple two unknown
// blocks (one per edge between free nodes); values are then accumulated block by block, in O(1)
// per block, without triplets or sorting.
#pragma once

#include <Eigen/Core>

#include <string>
#include <utility>
#include <vector>

namespace barymap::backend::detail {

class BlockSystem {
 public:
  // `block_size` unknowns per block, `num_blocks` blocks, `rhs_cols` right-hand sides, and the
  // block pairs (I, J), I != J, that will receive off-diagonal blocks (duplicates allowed).
  BlockSystem(int block_size, int num_blocks, const std::vector<std::pair<int, int>>& pairs, int rhs_cols);

  int blockSize() const { return B_; }
  int numBlocks() const { return n_; }
  int dimension() const { return B_ * n_; }

  // Adds block(I, I) += M (M symmetric B x B; the upper part is used).
  void addDiagonal(int I, const Eigen::Ref<const Eigen::MatrixXd>& M);
  // Adds the block coupling the two blocks of pair `pair_index`: N(I, J) += M, with (I, J) the
  // pair as given at construction (the transpose lands in the stored upper triangle if I > J).
  void addPair(int pair_index, const Eigen::Ref<const Eigen::MatrixXd>& M);
  // Right-hand side rows of block I (B x rhs_cols).
  Eigen::Block<Eigen::MatrixXd> rhs(int I) { return rhs_.middleRows(I * B_, B_); }
  const Eigen::MatrixXd& rhs() const { return rhs_; }
  void setZero();

  // Compressed-column upper triangle.
  const std::vector<int>& colPtr() const { return colptr_; }
  // (Built on the first call, which must not race with another.)
  const std::vector<int>& rowIdx() const;
  const std::vector<double>& values() const { return values_; }
  std::vector<double>& values() { return values_; }
  // The block pattern of the stored upper triangle: column block J holds the row blocks
  // blockRows()[blockStart()[J] .. blockStart()[J + 1]) (ascending, all < J), then its diagonal.
  const std::vector<int>& blockStart() const { return block_start_; }
  const std::vector<int>& blockRows() const { return block_rows_; }
  // A fill-reducing ordering of the blocks: AMD on the block graph; blockOrdering()[k] is the
  // block eliminated k-th.
  std::vector<int> blockOrdering() const;
  // The same expanded to the scalar unknowns block by block: what AMD on the scalar matrix finds,
  // at a fraction of the cost.
  std::vector<int> scalarOrdering() const;

 private:
  int B_;
  int n_;
  std::vector<int> colptr_;
  mutable std::vector<int> rowidx_;
  std::vector<double> values_;
  std::vector<int> low_count_;                 // per column block: number of row blocks above
  std::vector<int> block_rows_, block_start_;  // the unique row blocks above each column block
  std::vector<std::pair<int, int>> pairs_;     // as given
  std::vector<int> pair_slot_;                 // per pair: index of the row block in its column
  Eigen::MatrixXd rhs_;
};

}  // namespace barymap::backend::detail
