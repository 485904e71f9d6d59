// Back end (internal): how many threads the factorisations may use.
//
// The block Cholesky factors disjoint subtrees of the elimination tree on two threads of its own
// (plain std::threads that are joined, nothing spins: when the other core is busy the two simply
// share one). BARYMAP_THREADS=1 makes it serial.
//
// The dense kernels run single threaded: OpenBLAS and CHOLMOD's OpenMP regions busy-wait, and on
// pose graphs their threads cost more than they give. Measured on this 2-core machine, one thread against the threaded defaults: sphere2500
// linear 0.044 s vs 0.07-0.10 s, --refine 10 0.156 s vs 0.20-0.27 s, a 100k-node graph 1.00 s vs
// 0.92 s; and with the cores busy with other work, threaded factorisations were 20-40x slower
// (1.7-2.4 s for sphere2500). So one thread, unless BARYMAP_BLAS_THREADS asks for more.
#pragma once

#include <thread>

namespace barymap::detail {

// 1, or BARYMAP_BLAS_THREADS.
int blasThreads();

// Whether the back end may use a second thread of its own: BARYMAP_THREADS (default 2; 1 =
// serial) allows it and the machine has a second core. Every two-thread split and helper thread asks this.
bool twoThreads();

// Whether the BLAS may be called from two threads at once. OpenBLAS's serial and OpenMP builds
// share unlocked buffers (with Debian's libopenblas0-serial, 600 two-threaded solves of
// sphere2500 gave 11 spurious "not positive definite" failures and one wrong result); its
// pthreads build locks them. The reference BLAS, ATLAS, MKL and BLIS are reentrant.
bool blasIsReentrant();

// Sets OpenBLAS's thread count (if OpenBLAS is the BLAS; otherwise nothing).
void setBlasThreads(int threads);

// Runs task(0) and task(1): task(1) on a new thread when `concurrently`, else one after the
// other. task must not throw.
template <class Task>
void runBoth(bool concurrently, Task&& task) {
  if (concurrently) {
    std::thread second([&task] { task(1); });
    task(0);
    second.join();
  } else {
    task(0);
    task(1);
  }
}

// Runs body(begin, end) on [0, mid) and [mid, n), mid = n / 2, the two halves concurrently when
// two threads are allowed and n >= min_parallel. The split is the same either way, so a result
// combined from the two halves does not depend on the threads. body must not throw.
template <class Body>
void forTwoHalves(int n, int min_parallel, Body&& body) {
  const int mid = n / 2;
  runBoth(twoThreads() && n >= min_parallel,
          [&](int half) { half == 0 ? body(0, mid) : body(mid, n); });
}

// CHOLMOD's own OpenMP regions (Debian builds it with OpenMP) ask for their team size in the code,
// so omp_set_num_threads alone does not reach them. Dynamic teams let libgomp shrink them. Both
// settings belong to the calling thread and are restored on destruction, so the application's
// other OpenMP users (PCL) are not affected.
class ScopedOmpThreads {
 public:
  explicit ScopedOmpThreads(int threads);
  ~ScopedOmpThreads();
  ScopedOmpThreads(const ScopedOmpThreads&) = delete;
  ScopedOmpThreads& operator=(const ScopedOmpThreads&) = delete;

 private:
  void (*set_)(int) = nullptr;
  void (*set_dynamic_)(int) = nullptr;
  int previous_ = 1;
  int previous_dynamic_ = 0;
};

}  // namespace barymap::detail
