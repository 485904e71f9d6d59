// Back end (internal): the CHOLMOD wrapper (see cholmod_factorization.hpp). The only translation
// unit that includes CHOLMOD (block_system.cpp uses SuiteSparse's AMD).
#include "cholmod_factorization.hpp"

#include "threads.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

namespace barymap::backend::detail {

struct CholmodCholesky::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  Impl() {
    cholmod_start(&common);
    common.print = 0;
    common.error_handler = nullptr;
    // AMD alone, on the block graph: on pose graphs its fill is close to METIS's, and trying
    // several orderings (CHOLMOD's default) costs more than the factorisation itself.
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_GIVEN;  // the block-level AMD of BlockSystem
  }
  ~Impl() {
    if (factor) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
};

namespace {
// A cholmod_sparse view of the system's arrays (no copy).
cholmod_sparse view(const BlockSystem& system) {
  cholmod_sparse A{};
  A.nrow = A.ncol = static_cast<size_t>(system.dimension());
  A.nzmax = system.values().size();
  A.p = const_cast<int*>(system.colPtr().data());
  A.i = const_cast<int*>(system.rowIdx().data());
  A.x = const_cast<double*>(system.values().data());
  A.stype = 1;  // upper triangle stored
  A.itype = CHOLMOD_INT;
  A.xtype = CHOLMOD_REAL;
  A.dtype = CHOLMOD_DOUBLE;
  A.sorted = 1;
  A.packed = 1;
  return A;
}
}  // namespace

CholmodCholesky::CholmodCholesky() : impl_(new Impl) {}
CholmodCholesky::~CholmodCholesky() { delete impl_; }

void CholmodCholesky::analyze(const BlockSystem& system) {
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  cholmod_sparse A = view(system);
  ScopedOmpThreads omp(1);  // ordering and symbolic analysis: no parallel work worth the threads
  std::vector<int> perm = system.scalarOrdering();
  impl_->factor = cholmod_analyze_p(&A, perm.data(), nullptr, 0, &impl_->common);
  if (!impl_->factor) throw std::runtime_error("CHOLMOD analysis failed");
}

bool CholmodCholesky::factorize(const BlockSystem& system) {
  if (!impl_->factor) analyze(system);
  cholmod_sparse A = view(system);
  const int threads = blasThreads();
  setBlasThreads(threads);
  ScopedOmpThreads omp(threads);
  cholmod_factorize(&A, impl_->factor, &impl_->common);
  if (impl_->common.status == CHOLMOD_NOT_POSDEF) {
    error_ = "the normal equations are not positive definite (column " + std::to_string(impl_->factor->minor) + ")";
    return false;
  }
  if (impl_->common.status < CHOLMOD_OK) {
    error_ = "CHOLMOD factorisation failed (status " + std::to_string(impl_->common.status) + ")";
    return false;
  }
  return true;
}

Eigen::MatrixXd CholmodCholesky::solve(const Eigen::MatrixXd& B) const {
  cholmod_dense b{};
  b.nrow = static_cast<size_t>(B.rows());
  b.ncol = static_cast<size_t>(B.cols());
  b.nzmax = b.nrow * b.ncol;
  b.d = b.nrow;
  b.x = const_cast<double*>(B.data());
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  ScopedOmpThreads omp(blasThreads());
  cholmod_dense* x = cholmod_solve(CHOLMOD_A, impl_->factor, &b, &impl_->common);
  if (!x) throw std::runtime_error("CHOLMOD solve failed");
  Eigen::MatrixXd X = Eigen::Map<const Eigen::MatrixXd>(static_cast<const double*>(x->x), B.rows(), B.cols());
  cholmod_free_dense(&x, &impl_->common);
  return X;
}

}  // namespace barymap::backend::detail
