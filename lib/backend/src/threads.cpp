// Back end (internal): thread settings of the factorisations (see threads.hpp).
#include "threads.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace barymap::detail {

int blasThreads() {
  static const int fixed = [] {
    const char* v = std::getenv("BARYMAP_BLAS_THREADS");
    return v ? std::max(1, std::atoi(v)) : 1;
  }();
  return fixed;
}

bool twoThreads() {
  static const bool allowed = [] {
    const char* v = std::getenv("BARYMAP_THREADS");
    const int threads = v ? std::max(1, std::atoi(v)) : 2;
    return threads >= 2 && std::thread::hardware_concurrency() >= 2;
  }();
  return allowed;
}

bool blasIsReentrant() {
  static const bool reentrant = [] {
    using GetParallel = int (*)();
    const auto get = reinterpret_cast<GetParallel>(dlsym(RTLD_DEFAULT, "openblas_get_parallel"));
    return !get || get() == 1;  // not OpenBLAS, or its pthreads build
  }();
  return reentrant;
}

void setBlasThreads(int threads) {
  using Get = int (*)();
  using Set = void (*)(int);
  static const Get get = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  static const Set set = [] {
    for (const char* name : {"openblas_set_num_threads", "goto_set_num_threads"})
      if (auto f = reinterpret_cast<Set>(dlsym(RTLD_DEFAULT, name))) return f;
    return Set{nullptr};
  }();
  // Only when it changes: setting the count can restart OpenBLAS's thread server.
  static std::mutex mutex;
  const std::lock_guard<std::mutex> lock(mutex);
  if (set && (!get || get() != threads)) set(threads);
  // OpenBLAS's pthreads build starts its worker threads when it is loaded, and they spin for
  // ~0.1 s before sleeping: in a fresh process that is while the first solve runs, on the core
  // our own second thread needs (the CLI's sphere2500 solves: 0.020-0.036 s with them, 0.020-
  // 0.024 s with OPENBLAS_NUM_THREADS=1). With one BLAS thread they are shut down, once;
  // OpenBLAS starts them again if something asks it for more threads.
  static bool shut_down = false;
  if (threads == 1 && !shut_down) {
    shut_down = true;
    using Shutdown = int (*)();
    if (auto f = reinterpret_cast<Shutdown>(dlsym(RTLD_DEFAULT, "blas_thread_shutdown_"))) f();
  }
}

ScopedOmpThreads::ScopedOmpThreads(int threads) {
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

ScopedOmpThreads::~ScopedOmpThreads() {
  if (set_) set_(previous_);
  if (set_dynamic_) set_dynamic_(previous_dynamic_);
}

}  // namespace barymap::detail
