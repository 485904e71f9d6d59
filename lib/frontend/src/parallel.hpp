// Front end (internal): the one place its work runs in parallel. Algorithms say what may run at
// once (a loop over independent items, a task beside the caller, two halves of a computation);
// the threads, their hand-over and the errors are here. Every result is the one a single thread
// gives: items write to their own slots, and what is joined is joined in order.
#pragma once

#include <cstddef>
#include <functional>
#include <future>
#include <utility>

namespace barymap::frontend::detail {

// Runs body(0) .. body(n-1) on up to `threads` threads (the caller is one), each item once, in any
// order; returns when all have run. The exception of the lowest item that threw is rethrown.
void parallelFor(size_t n, int threads, const std::function<void(size_t)>& body);

// Runs part(0) and part(1), part(1) on the process's helper thread when `concurrently` (see
// barymap::backend::runInTwo): for work of a few hundred microseconds and more. part must not throw.
void runHalves(bool concurrently, const std::function<void(int)>& part);

// A task that runs beside the caller (on its own thread when `concurrently`, else when get() is
// called) and whose result get() waits for: reading the next scan while this one is tracked.
// A pending task is waited for when it is destroyed or replaced.
template <class T>
class Beside {
 public:
  Beside() = default;
  template <class F>
  Beside(bool concurrently, F&& task)
      : future_(std::async(concurrently ? std::launch::async : std::launch::deferred, std::forward<F>(task))) {}
  bool pending() const { return future_.valid(); }
  T get() { return future_.get(); }

 private:
  std::future<T> future_;
};

}  // namespace barymap::frontend::detail
