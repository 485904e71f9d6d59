// Back end (internal): the CHOLMOD wrapper. The only translation unit that includes SuiteSparse,
// so the choice of sparse solver is made here and nowhere else.
#include "block_system.hpp"

#include <cholmod.h>
#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <thread>

namespace barymap::detail {

namespace {
// OpenBLAS (Debian's default BLAS once installed) spins worker threads in every BLAS call. On the
// small dense blocks of a small factorisation they do not pay, and on a machine busy with anything
// else they cost 20-50x (sphere2500: 2.4 s per solve instead of 0.06 s while a build ran). Larger
// factorisations gain from them on a quiet machine (sphere2500's 4n stage and the 6n refinement:
// 1.7x), but under load they suffer the same (1.8 s instead of 0.06 s). So: one thread below 1e8
// flops, all cores above, unless BARYMAP_BLAS_THREADS says how many (1 for an application whose
// other threads keep the cores busy). Through dlsym, so that any other BLAS is left alone.
void setBlasThreads(double flops) {
  using SetThreads = void (*)(int);
  static const SetThreads set = [] {
    for (const char* name : {"openblas_set_num_threads", "goto_set_num_threads"})
      if (auto f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, name))) return f;
    return SetThreads{nullptr};
  }();
  static const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  static const int fixed = [] {
    const char* v = std::getenv("BARYMAP_BLAS_THREADS");
    return v ? std::max(0, std::atoi(v)) : 0;
  }();
  if (set) set(fixed > 0 ? fixed : (flops < 1e8 ? 1 : cores));
}
}  // namespace

struct SparseCholesky::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  Impl() {
    cholmod_start(&common);
    common.print = 0;
    common.error_handler = nullptr;
    // AMD alone: on pose graphs its fill is close to METIS's, and trying several orderings
    // (CHOLMOD's default) costs more than the factorisation itself.
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_AMD;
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

SparseCholesky::SparseCholesky() : impl_(new Impl) {}
SparseCholesky::~SparseCholesky() { delete impl_; }

void SparseCholesky::analyze(const BlockSystem& system) {
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  cholmod_sparse A = view(system);
  impl_->factor = cholmod_analyze(&A, &impl_->common);
  if (!impl_->factor) throw std::runtime_error("CHOLMOD analysis failed");
}

bool SparseCholesky::factorize(const BlockSystem& system) {
  if (!impl_->factor) analyze(system);
  cholmod_sparse A = view(system);
  setBlasThreads(impl_->common.fl);
  cholmod_factorize(&A, impl_->factor, &impl_->common);
  if (impl_->common.status == CHOLMOD_NOT_POSDEF) {
    error_ = "the normal equations are not positive definite (column " +
             std::to_string(impl_->factor->minor) + ")";
    return false;
  }
  if (impl_->common.status < CHOLMOD_OK) {
    error_ = "CHOLMOD factorisation failed (status " + std::to_string(impl_->common.status) + ")";
    return false;
  }
  return true;
}

Eigen::MatrixXd SparseCholesky::solve(const Eigen::MatrixXd& B) const {
  cholmod_dense b{};
  b.nrow = static_cast<size_t>(B.rows());
  b.ncol = static_cast<size_t>(B.cols());
  b.nzmax = b.nrow * b.ncol;
  b.d = b.nrow;
  b.x = const_cast<double*>(B.data());
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* x = cholmod_solve(CHOLMOD_A, impl_->factor, &b, &impl_->common);
  if (!x) throw std::runtime_error("CHOLMOD solve failed");
  Eigen::MatrixXd X = Eigen::Map<const Eigen::MatrixXd>(static_cast<const double*>(x->x),
                                                        B.rows(), B.cols());
  cholmod_free_dense(&x, &impl_->common);
  return X;
}

}  // namespace barymap::detail
