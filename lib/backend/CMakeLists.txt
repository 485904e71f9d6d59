barymap_library(backend
  SOURCES
    src/pose_graph.cpp
    src/se3.cpp
    src/barycentric.cpp
    src/block_system.cpp
    src/block_cholesky.cpp
    src/blas_threads.cpp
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
  PRIVATE_DEPS CHOLMOD::CHOLMOD LAPACK::LAPACK ${CMAKE_DL_LIBS})
# The block Cholesky's kernels use OpenMP simd reductions (no OpenMP runtime).
set_source_files_properties(src/block_cholesky.cpp PROPERTIES COMPILE_OPTIONS -fopenmp-simd)
