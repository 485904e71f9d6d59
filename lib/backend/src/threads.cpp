// Back end (internal): thread settings of the factorisations (see threads.hpp).
#include "threads.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>

namespace barymap::detail {

int blasThreads() {
  static const int fixed = [] {
    const char* v = std::getenv("BARYMAP_BLAS_THREADS");
    return v ? std::max(1, std::atoi(v)) : 1;
  }();
  return fixed;
}

int factorThreads() {
  static const int fixed = [] {
    const char* v = std::getenv("BARYMAP_THREADS");
    return v ? std::max(1, std::atoi(v)) : 2;
  }();
  return fixed;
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
  using SetThreads = void (*)(int);
  static const SetThreads set = [] {
    for (const char* name : {"openblas_set_num_threads", "goto_set_num_threads"})
      if (auto f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, name))) return f;
    return SetThreads{nullptr};
  }();
  if (set) set(threads);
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
