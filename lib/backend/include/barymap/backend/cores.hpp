// The CPUs this process may use, for the sizes of thread pools, and the process's helper thread.
#pragma once

#include <barymap/backend/old_names.hpp>

#include <functional>

namespace barymap::backend {

// The CPUs this process may run on (its affinity mask: a container's or taskset's, not the
// machine's), at most the whole CPUs of a cgroup v2 quota (a container run with --cpus=1.5: 1);
// at least 1.
int availableCores();

// The threads barymap may run at once, at most (1: every part serial, with the same results;
// default: availableCores()). The command line sets it from scale.workers or --threads; set it
// before the work starts, not while a solve or a mapping run is under way.
void setMaxThreads(int threads);
int maxThreads();

// Runs part(0) and part(1) and returns when both have run: part(1) on the helper thread the back
// end's factorisations use when `concurrently` and a second thread is allowed (maxThreads()) and
// a second CPU is there,
// on the calling thread when the helper has not started it by the time part(0) is done (a busy
// helper delays nothing); else one after the other. For work of a few hundred microseconds and
// more (the hand-over costs about one). part must not throw.
void runInTwo(bool concurrently, const std::function<void(int)>& part);

// The vector code the factorisation's small kernels run on this CPU: "avx512", "avx2" or
// "generic" (capped by the environment variable BARYMAP_KERNELS), for naming beside a timing.
const char* denseKernelsName();

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using backend::availableCores;
using backend::maxThreads;
using backend::runInTwo;
using backend::setMaxThreads;
}  // namespace barymap
