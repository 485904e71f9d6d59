// Front end (internal): the parallel helpers (see parallel.hpp).
#include "parallel.hpp"

#include <barymap/backend/cores.hpp>

#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace barymap::frontend::detail {

using namespace barymap::backend;

void parallelFor(size_t n, int threads, const std::function<void(size_t)>& body) {
  const int workers = static_cast<int>(std::min<size_t>(n, static_cast<size_t>(std::max(1, threads))));
  std::vector<std::exception_ptr> errors(n);  // rethrown here, not lost in a helper
  std::atomic<size_t> next{0};
  const auto work = [&]() {
    for (size_t i = next++; i < n; i = next++) {
      try {
        body(i);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  {
    std::vector<std::thread> helpers;
    for (int t = 1; t < workers; ++t) helpers.emplace_back(work);
    work();
    for (std::thread& t : helpers) t.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

void runHalves(bool concurrently, const std::function<void(int)>& part) { runInTwo(concurrently, part); }

}  // namespace barymap::frontend::detail
