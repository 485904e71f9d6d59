// Back end (internal): thread settings of the factorisations (see threads.hpp).
#include "threads.hpp"

#include <barymap/backend/cores.hpp>

#include <dlfcn.h>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define BARYMAP_PAUSE() _mm_pause()
#else
#define BARYMAP_PAUSE() std::this_thread::yield()
#endif

namespace barymap::backend::detail {

int blasThreads() { return 1; }

bool twoThreads() {
  // The CPUs this process may use: the helper waits actively, and on one CPU it would take turns
  // with the thread it helps.
  static const bool two_cpus = availableCores() >= 2;
  return two_cpus && maxThreads() >= 2;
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
  // our own second thread needs. With one BLAS thread they are shut down, once, through
  // OpenBLAS's internal blas_thread_shutdown_, looked up at run time (absent: skipped); OpenBLAS
  // starts them again if something asks it for more threads.
  static bool shut_down = false;
  if (threads == 1 && !shut_down) {
    shut_down = true;
    using Shutdown = int (*)();
    if (auto f = reinterpret_cast<Shutdown>(dlsym(RTLD_DEFAULT, "blas_thread_shutdown_"))) f();
  }
}

namespace {

// How long the helper waits actively for its next task before it sleeps. A solve's splits and a
// registration's steps follow each other within tens of microseconds; a longer wait takes the
// core from the mapper's other threads between registrations.
constexpr double kSpinSeconds = 0.0002;

class Helper {
 public:
  // Never destroyed (its thread may outlive static destructors). In a forked child the thread is
  // gone: the child makes a new helper on its first post (the old one is left as it was).
  static Helper& instance() {
    static const bool registered = [] {
      pthread_atfork(nullptr, nullptr, [] { current() = nullptr; });
      return true;
    }();
    (void)registered;
    static std::mutex creating;
    const std::lock_guard<std::mutex> lock(creating);
    if (!current()) current() = new Helper;
    return *current();
  }

  void post(std::shared_ptr<Ticket> ticket, bool urgent) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      (urgent ? urgent_ : background_).push_back(std::move(ticket));
      if (!running_) start();
    }
    posted_.fetch_add(1, std::memory_order_release);
    if (sleeping_.load(std::memory_order_acquire)) wake_.notify_one();
  }

 private:
  static Helper*& current() {
    static Helper* helper = nullptr;
    return helper;
  }

  void start() {
    running_ = true;
#if defined(__linux__)
    // The new thread is placed on another CPU than this one. Left to the scheduler, it often
    // waits on this CPU's run queue behind the calling thread until a load-balancing tick moves
    // it, milliseconds late. Once running it may go anywhere again.
    cpu_set_t allowed;
    if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) {
      cpu_set_t others = allowed;
      const int here = sched_getcpu();
      if (here >= 0) CPU_CLR(here, &others);
      pthread_attr_t attr;
      pthread_attr_init(&attr);
      if (CPU_COUNT(&others) > 0) pthread_attr_setaffinity_np(&attr, sizeof others, &others);
      allowed_ = allowed;
      pthread_t thread;
      const bool started = pthread_create(&thread, &attr, &Helper::run, this) == 0;
      pthread_attr_destroy(&attr);
      if (started) {
        pthread_detach(thread);
        return;
      }
    }
#endif
    std::thread([this] { loop(); }).detach();
  }

#if defined(__linux__)
  static void* run(void* self) {
    Helper* helper = static_cast<Helper*>(self);
    pthread_setaffinity_np(pthread_self(), sizeof helper->allowed_, &helper->allowed_);
    helper->loop();
    return nullptr;
  }
  cpu_set_t allowed_;
#endif

  std::shared_ptr<Ticket> next() {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (auto* queue : {&urgent_, &background_})
      if (!queue->empty()) {
        std::shared_ptr<Ticket> t = std::move(queue->front());
        queue->pop_front();
        return t;
      }
    return nullptr;
  }

  void loop() {
    for (;;) {
      if (std::shared_ptr<Ticket> t = next()) {
        t->runIfUnclaimed();
        continue;
      }
      // Nothing queued: wait actively for a while, then sleep until the next post.
      const long seen = posted_.load(std::memory_order_acquire);
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(kSpinSeconds);
      bool posted = false;
      for (int i = 0; !posted; ++i) {
        BARYMAP_PAUSE();
        posted = posted_.load(std::memory_order_acquire) != seen;
        if ((i & 63) == 63) {
          if (std::chrono::steady_clock::now() > until) break;
          // A thread ready on this CPU (the mapper's prefetch, its loop search) runs meanwhile;
          // with none the call returns at once. A late helper delays nothing (Ticket::wait).
          std::this_thread::yield();
        }
      }
      if (posted) continue;
      std::unique_lock<std::mutex> lock(mutex_);
      sleeping_.store(true, std::memory_order_release);
      wake_.wait(lock, [&] { return !urgent_.empty() || !background_.empty(); });
      sleeping_.store(false, std::memory_order_release);
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::shared_ptr<Ticket>> urgent_, background_;
  std::atomic<long> posted_{0};
  std::atomic<bool> sleeping_{false};
  bool running_ = false;
};

}  // namespace

void waitActively(int& rounds) {
  if (++rounds < 4096)
    BARYMAP_PAUSE();
  else
    std::this_thread::yield();
}

bool Ticket::runIfUnclaimed() {
  int expected = 0;
  if (!state_.compare_exchange_strong(expected, 1, std::memory_order_acq_rel)) return false;
  try {
    task_();
  } catch (...) {
    error_ = std::current_exception();
  }
  state_.store(2, std::memory_order_release);
  return true;
}

void Ticket::wait() {
  if (!runIfUnclaimed())
    for (int rounds = 0; state_.load(std::memory_order_acquire) != 2;) waitActively(rounds);
  if (error_) std::rethrow_exception(error_);
}

void startHelper() {
  // An empty task: a helper asleep (idle for more than kSpinSeconds) wakes now, before the first
  // real task comes, and is waiting actively by then.
  if (twoThreads()) Helper::instance().post(std::make_shared<Ticket>([] {}), true);
}

std::shared_ptr<Ticket> post(std::function<void()> task, bool urgent) {
  auto ticket = std::make_shared<Ticket>(std::move(task));
  if (twoThreads()) Helper::instance().post(ticket, urgent);
  return ticket;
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

}  // namespace barymap::backend::detail
