// The project's one timing helper: wall-clock stage times for reports. It lives in the back end,
// the lowest library, so that every layer (front end, apps, benchmarks) uses the same one.
#pragma once

#include <barymap/backend/old_names.hpp>

#include <chrono>
#include <string>

namespace barymap::backend {

struct StageTime {
  std::string name;
  double seconds = 0.0;
};

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  // Seconds since the start or the last lap, and a new lap begins.
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - start_).count();
    start_ = now;
    return s;
  }
  // Seconds since the start or the last lap, without starting a new one.
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using StageTime BARYMAP_OLD_NAME(StageTime) = backend::StageTime;
using Stopwatch BARYMAP_OLD_NAME(Stopwatch) = backend::Stopwatch;
}  // namespace barymap
