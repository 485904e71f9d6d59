// The CPUs this process may use, for the sizes of thread pools.
#pragma once

namespace barymap {

// The CPUs this process may run on (its affinity mask: a container's or taskset's, not the
// machine's), at most the whole CPUs of a cgroup v2 quota (a container run with --cpus=1.5: 1);
// at least 1.
int availableCores();

}  // namespace barymap
