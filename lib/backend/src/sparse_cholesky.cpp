// Back end (internal): the CHOLMOD wrapper. The only translation unit that includes SuiteSparse,
// so the choice of sparse solver is made here and nowhere else.
#include "block_system.hpp"

#include <cholmod.h>
#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

namespace barymap::detail {

namespace {
// Threads: OpenBLAS and CHOLMOD's OpenMP regions busy-wait, and on pose graphs their threads cost
// more than they give. Measured on this 2-core machine, one thread against the threaded defaults:
// sphere2500 linear 0.044 s vs 0.07-0.10 s, --refine 10 0.156 s vs 0.20-0.27 s, a 100k-node graph
// 1.00 s vs 0.92 s; and with the cores busy with other work, threaded factorisations were 20-40x
// slower (1.7-2.4 s for sphere2500). So one thread, unless BARYMAP_BLAS_THREADS asks for more.
int threadsFor() {
  static const int fixed = [] {
    const char* v = std::getenv("BARYMAP_BLAS_THREADS");
    return v ? std::max(1, std::atoi(v)) : 1;
  }();
  return fixed;
}

void setBlasThreads(int threads) {
  using SetThreads = void (*)(int);
  static const SetThreads set = [] {
    for (const char* name : {"openblas_set_num_threads", "goto_set_num_threads"})
      if (auto f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, name))) return f;
    return SetThreads{nullptr};
  }();
  if (set) set(threads);
}

// CHOLMOD's own OpenMP regions (Debian builds it with OpenMP) ask for their team size in the code,
// so omp_set_num_threads alone does not reach them, and their threads cost more than they give on
// pose graphs (sphere2500: 0.10 s per solve with them, 0.037-0.045 s without). Dynamic teams let
// libgomp shrink them. Both settings belong to the calling thread and are restored afterwards, so
// the application's other OpenMP users (PCL) are not affected.
class ScopedOmpThreads {
 public:
  explicit ScopedOmpThreads(int threads) {
    using Get = int (*)();
    using Set = void (*)(int);
    static const Get get = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "omp_get_max_threads"));
    static const Set set = reinterpret_cast<Set>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"));
    static const Get get_dynamic = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "omp_get_dynamic"));
    static const Set set_dynamic = reinterpret_cast<Set>(dlsym(RTLD_DEFAULT, "omp_set_dynamic"));
    if (get && set) {
      set_ = set;
      previous_ = get();
      set(threads);
    }
    if (get_dynamic && set_dynamic && threads == 1) {
      set_dynamic_ = set_dynamic;
      previous_dynamic_ = get_dynamic();
      set_dynamic(1);
    }
  }
  ~ScopedOmpThreads() {
    if (set_) set_(previous_);
    if (set_dynamic_) set_dynamic_(previous_dynamic_);
  }
  ScopedOmpThreads(const ScopedOmpThreads&) = delete;
  ScopedOmpThreads& operator=(const ScopedOmpThreads&) = delete;

 private:
  void (*set_)(int) = nullptr;
  void (*set_dynamic_)(int) = nullptr;
  int previous_ = 1;
  int previous_dynamic_ = 0;
};
}  // namespace

struct SparseCholesky::Impl {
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

SparseCholesky::SparseCholesky() : impl_(new Impl) {}
SparseCholesky::~SparseCholesky() { delete impl_; }

void SparseCholesky::analyze(const BlockSystem& system) {
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  cholmod_sparse A = view(system);
  ScopedOmpThreads omp(1);  // ordering and symbolic analysis: no parallel work worth the threads
  std::vector<int> perm = system.scalarOrdering();
  impl_->factor = cholmod_analyze_p(&A, perm.data(), nullptr, 0, &impl_->common);
  if (!impl_->factor) throw std::runtime_error("CHOLMOD analysis failed");
}

bool SparseCholesky::factorize(const BlockSystem& system) {
  if (!impl_->factor) analyze(system);
  cholmod_sparse A = view(system);
  const int threads = threadsFor();
  setBlasThreads(threads);
  ScopedOmpThreads omp(threads);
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
  ScopedOmpThreads omp(threadsFor());
  cholmod_dense* x = cholmod_solve(CHOLMOD_A, impl_->factor, &b, &impl_->common);
  if (!x) throw std::runtime_error("CHOLMOD solve failed");
  Eigen::MatrixXd X = Eigen::Map<const Eigen::MatrixXd>(static_cast<const double*>(x->x),
                                                        B.rows(), B.cols());
  cholmod_free_dense(&x, &impl_->common);
  return X;
}

}  // namespace barymap::detail
