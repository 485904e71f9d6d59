// Back end (internal): the one interface to the sparse Cholesky factorisations of the normal
// equations. Every solver stage hands a BlockSystem to a Factorization and reads back solutions;
// how the work is ordered, shared between threads or overlapped with the caller's is decided
// here, in sparse/, and nowhere else.
//
// Two implementations, chosen by SolveOptions::linear_solver:
//  * BlockCholesky (block_cholesky.hpp): supernodal multifrontal on the block graph, one analysis
//    for every block size, two threads;
//  * CHOLMOD (cholmod_factorization.hpp): SuiteSparse's supernodal Cholesky on the scalar matrix.
// Both give the same factor up to rounding (tests/backend/test_block_cholesky.cpp).
#pragma once

#include <barymap/backend/solve_options.hpp>

#include "block_system.hpp"

#include <Eigen/Core>

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace barymap::backend::detail {

class Factorization {
 public:
  virtual ~Factorization() = default;

  // The symbolic analysis of the pattern: `num_blocks` blocks coupled by `pairs` (as for
  // BlockSystem). It may run while the caller goes on: the next call waits for it. Buffers are
  // sized for systems of up to `max_block_size`.
  virtual void analyze(int num_blocks, const std::vector<std::pair<int, int>>& pairs, int max_block_size) = 0;
  // Factors a system of the analysed pattern, of any block size. False, with error(), when the
  // matrix is not positive definite.
  virtual bool factorize(const BlockSystem& system) = 0;
  // Builds a system of the pattern (block size `block_size`, no right-hand side) with `assemble`
  // and factors it, possibly while the caller goes on: the next solve() waits for it and throws
  // std::runtime_error naming `what` if it failed. For a matrix known before its right-hand side;
  // needs analyze() first.
  virtual void factorizeLater(int block_size, std::function<void(BlockSystem&)> assemble, std::string what) = 0;
  // Solves N X = B with the last factorisation.
  virtual Eigen::MatrixXd solve(const Eigen::MatrixXd& B) = 0;
  virtual const std::string& error() const = 0;
  // A second factorisation of the same pattern (sharing this one's analysis where the
  // implementation can).
  virtual std::unique_ptr<Factorization> sharingAnalysis() const = 0;
};

// The factorisation of that type (Auto: the block Cholesky; solvers resolve Auto per mode).
std::unique_ptr<Factorization> makeFactorization(LinearSolverType type);

// Readies what the factorisations run on (the helper thread, BLAS settings), so that the first
// one does not wait for it. Optional: a solve calls it before its own preparation.
void prepareFactorizations();

// Factors and solves, throwing std::runtime_error with `what` in the message on failure.
Eigen::MatrixXd factorAndSolve(Factorization& factorization, const BlockSystem& system, const std::string& what);

// The message of a factorisation that failed: `what`, the reason, and what it means for a graph.
std::string factorizationFailure(const std::string& what, const std::string& error);

}  // namespace barymap::backend::detail
