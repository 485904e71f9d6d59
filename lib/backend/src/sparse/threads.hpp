// Back end (internal): the back end's second thread, and how many threads the factorisations
// may use. In the back end only sparse/ uses it (the algorithms hand their systems to a
// Factorization); the front end hands work to the same helper through barymap::runInTwo.
//
// The block Cholesky shares the tasks of its elimination tree between two threads, its
// triangular solves split in two, and a Factorization prepares its analysis and deferred
// factorisations alongside the caller. All of that runs on one helper thread kept for the process
// (started on first use), not on a thread per split: a new thread or a sleeping one starts tens
// of microseconds after it is asked, one that waits actively within a microsecond, and a solve
// hands over work about fifteen times. So the helper waits actively for a little while after
// each task (kSpinSeconds in threads.cpp), then sleeps. A task the helper has not started yet
// when its result is wanted is run by the thread that wants it (Ticket::wait): a busy helper
// delays nothing, and nothing deadlocks when the helper itself posts and waits.
// barymap::setMaxThreads(1) makes everything serial.
//
// The dense kernels run single threaded: OpenBLAS's and CHOLMOD's OpenMP threads busy-wait, and on
// pose graphs they cost more than they give, most of all on a loaded machine
// (docs/benchmarks.md). So one thread.
#pragma once

#include <atomic>
#include <exception>
#include <functional>
#include <memory>

namespace barymap::backend::detail {

// The dense kernels' threads: 1.
int blasThreads();

// Whether the back end may use a second thread of its own: barymap::maxThreads() allows it and
// the process may run on a second CPU. Every split and the helper ask this.
bool twoThreads();

// Whether the BLAS may be called from two threads at once. OpenBLAS's serial and OpenMP builds
// share unlocked buffers (two-threaded solves then gave spurious "not positive definite"
// failures and wrong results); its pthreads build locks them. The reference BLAS, ATLAS, MKL and BLIS are reentrant.
bool blasIsReentrant();

// Sets OpenBLAS's thread count (if OpenBLAS is the BLAS; otherwise nothing).
void setBlasThreads(int threads);

// A task handed to the helper thread. wait() returns when it has run, running it on the calling
// thread if the helper has not started it, and rethrows what it threw.
class Ticket {
 public:
  explicit Ticket(std::function<void()> task) : task_(std::move(task)) {}
  void wait();
  // Runs the task unless another thread has claimed it; true if this call ran it.
  bool runIfUnclaimed();

 private:
  std::function<void()> task_;
  std::atomic<int> state_{0};  // 0 waiting, 1 running, 2 done
  std::exception_ptr error_;
};

// Starts the helper thread if it is not running, or wakes it if it sleeps (when two threads are
// allowed): either takes a while, so a solve does this before its first split.
void startHelper();

// Hands `task` to the helper thread (urgent tasks go before background ones), or, when two
// threads are not allowed, leaves it to wait().
std::shared_ptr<Ticket> post(std::function<void()> task, bool urgent = true);

// One round of an active wait: the CPU's spin-wait hint for the first 4096 rounds, then a yield
// to other threads. `rounds` counts them (the caller resets it when the wait is over).
void waitActively(int& rounds);

// Runs task(0) and task(1): task(1) on the helper thread when `concurrently`, else one after the
// other. task must not throw.
template <class Task>
void runBoth(bool concurrently, Task&& task) {
  if (concurrently) {
    const std::shared_ptr<Ticket> second = post([&task] { task(1); });
    task(0);
    second->wait();
  } else {
    task(0);
    task(1);
  }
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

}  // namespace barymap::backend::detail
