barymap_library(backend
  SOURCES
    src/pose_graph.cpp
    src/se3.cpp
    src/barycentric.cpp
    src/block_system.cpp
    src/block_cholesky.cpp
    src/threads.cpp
    src/sparse_cholesky.cpp
    src/anchored_layout.cpp
    src/scale.cpp
    src/frames.cpp
    src/paper_solver.cpp
    src/linear_solver.cpp
    src/refine.cpp
    src/solve.cpp
    src/metrics.cpp
    src/outliers.cpp
    src/gnss_solver.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS CHOLMOD::CHOLMOD LAPACK::LAPACK Threads::Threads ${CMAKE_DL_LIBS})
