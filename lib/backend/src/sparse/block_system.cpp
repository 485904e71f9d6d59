// Back end (internal): block-sparse symmetric assembly.
#include "block_system.hpp"

#include <amd.h>

#include <algorithm>
#include <stdexcept>

namespace barymap::backend::detail {

BlockSystem::BlockSystem(int block_size, int num_blocks, const std::vector<std::pair<int, int>>& pairs, int rhs_cols)
    : B_(block_size), n_(num_blocks), pairs_(pairs) {
  // Row blocks above the diagonal of each column block: the smaller index of each pair goes into
  // the column of the larger one.
  std::vector<int> count(n_ + 1, 0);
  for (const auto& [a, b] : pairs_) {
    if (a == b || a < 0 || b < 0 || a >= n_ || b >= n_) {
      throw std::invalid_argument("BlockSystem: bad block pair");
    }
    ++count[std::max(a, b) + 1];
  }
  std::vector<int> start(n_ + 1, 0);
  for (int j = 0; j < n_; ++j) start[j + 1] = start[j] + count[j + 1];
  std::vector<int> rows(start[n_]);
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (const auto& [a, b] : pairs_) rows[fill[std::max(a, b)]++] = std::min(a, b);
  // Sort and deduplicate each column's row blocks.
  std::vector<int> ustart(n_ + 1, 0);
  std::vector<int> urows;
  urows.reserve(rows.size());
  for (int j = 0; j < n_; ++j) {
    auto first = rows.begin() + start[j], last = rows.begin() + start[j + 1];
    std::sort(first, last);
    last = std::unique(first, last);
    urows.insert(urows.end(), first, last);
    ustart[j + 1] = static_cast<int>(urows.size());
  }
  low_count_.resize(n_);
  for (int j = 0; j < n_; ++j) low_count_[j] = ustart[j + 1] - ustart[j];
  block_rows_ = urows;
  block_start_ = ustart;

  // Scalar compressed columns: column J*B+b holds the B rows of every row block above, then the
  // rows J*B .. J*B+b of the diagonal block.
  const long long nnz = static_cast<long long>(urows.size()) * B_ * B_ + static_cast<long long>(n_) * B_ * (B_ + 1) / 2;
  if (nnz > 2000000000LL) throw std::length_error("BlockSystem: too many non-zeros");
  colptr_.resize(static_cast<size_t>(n_) * B_ + 1);
  values_.assign(static_cast<size_t>(nnz), 0.0);
  int pos = 0;
  for (int J = 0; J < n_; ++J) {
    for (int b = 0; b < B_; ++b) {
      colptr_[J * B_ + b] = pos;
      pos += low_count_[J] * B_ + b + 1;
    }
  }
  colptr_[static_cast<size_t>(n_) * B_] = pos;

  pair_slot_.resize(pairs_.size());
  for (size_t p = 0; p < pairs_.size(); ++p) {
    const int lo = std::min(pairs_[p].first, pairs_[p].second);
    const int hi = std::max(pairs_[p].first, pairs_[p].second);
    const auto first = urows.begin() + ustart[hi], last = urows.begin() + ustart[hi + 1];
    pair_slot_[p] = static_cast<int>(std::lower_bound(first, last, lo) - first);
  }
  rhs_ = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n_) * B_, rhs_cols);
}

const std::vector<int>& BlockSystem::rowIdx() const {
  // Built on first use: only CHOLMOD's view needs the scalar row indices.
  if (rowidx_.empty() && !values_.empty()) {
    rowidx_.resize(values_.size());
    int pos = 0;
    for (int J = 0; J < n_; ++J)
      for (int b = 0; b < B_; ++b) {
        for (int k = block_start_[J]; k < block_start_[J + 1]; ++k)
          for (int a = 0; a < B_; ++a) rowidx_[pos++] = block_rows_[k] * B_ + a;
        for (int a = 0; a <= b; ++a) rowidx_[pos++] = J * B_ + a;
      }
  }
  return rowidx_;
}

void BlockSystem::addDiagonal(int I, const Eigen::Ref<const Eigen::MatrixXd>& M) {
  const int low = low_count_[I];
  for (int b = 0; b < B_; ++b) {
    double* col = values_.data() + colptr_[I * B_ + b] + low * B_;
    for (int a = 0; a <= b; ++a) col[a] += M(a, b);
  }
}

void BlockSystem::addPair(int pair_index, const Eigen::Ref<const Eigen::MatrixXd>& M) {
  const auto [I, J] = pairs_[pair_index];
  const int slot = pair_slot_[pair_index];
  const int hi = std::max(I, J);
  const bool transposed = I > J;  // stored block is (min, max): M^T when I > J
  for (int b = 0; b < B_; ++b) {
    double* col = values_.data() + colptr_[hi * B_ + b] + slot * B_;
    for (int a = 0; a < B_; ++a) col[a] += transposed ? M(b, a) : M(a, b);
  }
}

std::vector<int> BlockSystem::blockOrdering() const {
  // Both triangles of the block graph, without the diagonal, in compressed columns for AMD.
  std::vector<int> count(n_ + 1, 0);
  for (int J = 0; J < n_; ++J)
    for (int k = block_start_[J]; k < block_start_[J + 1]; ++k) ++count[J + 1], ++count[block_rows_[k] + 1];
  for (int j = 0; j < n_; ++j) count[j + 1] += count[j];
  std::vector<int> rows(count[n_]), fill(count.begin(), count.end() - 1);
  for (int J = 0; J < n_; ++J)
    for (int k = block_start_[J]; k < block_start_[J + 1]; ++k) {
      const int I = block_rows_[k];
      rows[fill[J]++] = I;
      rows[fill[I]++] = J;
    }
  std::vector<int> perm(n_);
  if (n_ > 0 && amd_order(n_, count.data(), rows.data(), perm.data(), nullptr, nullptr) < AMD_OK) {
    for (int k = 0; k < n_; ++k) perm[k] = k;  // AMD failed (out of memory): natural order
  }
  return perm;
}

std::vector<int> BlockSystem::scalarOrdering() const {
  const std::vector<int> perm = blockOrdering();
  std::vector<int> scalar(static_cast<size_t>(n_) * B_);
  for (int k = 0; k < n_; ++k)
    for (int b = 0; b < B_; ++b) scalar[static_cast<size_t>(k) * B_ + b] = perm[k] * B_ + b;
  return scalar;
}

void BlockSystem::setZero() {
  std::fill(values_.begin(), values_.end(), 0.0);
  rhs_.setZero();
}

}  // namespace barymap::backend::detail
