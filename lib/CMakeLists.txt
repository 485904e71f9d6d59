# Each room of the library is its own target, in data-path order.
#   backend/  pose graph and the linear barycentric solver (Eigen + CHOLMOD, never PCL)
#   io/       graph and trajectory file formats, reports, atomic file writes
add_subdirectory(backend)
add_subdirectory(io)
#   sim/      synthetic data with known truth: pose graphs (and, later, LiDAR scans)
add_subdirectory(sim)
