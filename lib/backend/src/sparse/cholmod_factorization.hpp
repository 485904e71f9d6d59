// Back end (internal): CHOLMOD's supernodal Cholesky of a BlockSystem (the one place SuiteSparse's
// CHOLMOD is included).
#pragma once

#include "block_system.hpp"

#include <Eigen/Core>

#include <string>

namespace barymap::backend::detail {

class CholmodCholesky {
 public:
  CholmodCholesky();
  ~CholmodCholesky();
  CholmodCholesky(const CholmodCholesky&) = delete;
  CholmodCholesky& operator=(const CholmodCholesky&) = delete;

  // Symbolic analysis (ordering, supernodes) of the scalar matrix; needed once per pattern and
  // block size.
  void analyze(const BlockSystem& system);
  // Numeric factorisation; returns false (and sets error()) when the matrix is not positive
  // definite. Analyzes first if that has not been done.
  bool factorize(const BlockSystem& system);
  // Solves N X = B for the factored N.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;
  const std::string& error() const { return error_; }

 private:
  struct Impl;
  Impl* impl_;
  std::string error_;
};

}  // namespace barymap::backend::detail
