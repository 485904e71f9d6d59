// The CPUs this process may use (see cores.hpp).
#include <barymap/backend/cores.hpp>

#include "sparse/threads.hpp"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <thread>

namespace barymap::backend {

int availableCores() {
  int cpus = static_cast<int>(std::thread::hardware_concurrency());
#if defined(__linux__)
  cpu_set_t mask;
  if (sched_getaffinity(0, sizeof mask, &mask) == 0) cpus = CPU_COUNT(&mask);
  if (std::FILE* f = std::fopen("/sys/fs/cgroup/cpu.max", "r")) {
    double quota = 0.0, period = 0.0;  // "max 100000" (no quota) reads no quota
    if (std::fscanf(f, "%lf %lf", &quota, &period) == 2 && period > 0.0)
      cpus = std::min(cpus, static_cast<int>(quota / period));
    std::fclose(f);
  }
#endif
  return std::max(1, cpus);
}

namespace {
std::atomic<int> max_threads{0};  // 0: not set, availableCores()
}  // namespace

void setMaxThreads(int threads) { max_threads = std::max(1, threads); }

int maxThreads() {
  const int set = max_threads.load();
  if (set > 0) return set;
  // Read once: availableCores() opens a file, and the solves and GICP ask for every split.
  static const int cores = availableCores();
  return cores;
}

void runInTwo(bool concurrently, const std::function<void(int)>& part) {
  detail::runBoth(concurrently && detail::twoThreads(), part);
}

}  // namespace barymap::backend
