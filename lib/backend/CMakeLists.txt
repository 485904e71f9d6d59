barymap_library(backend
  SOURCES
    src/cores.cpp
    src/pose_graph.cpp
    src/se3.cpp
    src/metrics.cpp
    src/frames.cpp
    src/anchored_layout.cpp
    src/edge_normals.cpp
    src/sparse/block_system.cpp
    src/sparse/block_cholesky.cpp
    src/sparse/dense_kernels.cpp
    src/sparse/cholmod_factorization.cpp
    src/sparse/factorization.cpp
    src/sparse/threads.cpp
    src/paper/barycentric.cpp
    src/paper/scale.cpp
    src/paper/paper_solver.cpp
    src/linear_solver.cpp
    src/refine.cpp
    src/solve.cpp
    src/gnss_solver.cpp
    src/outliers.cpp
    src/optimize.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS CHOLMOD::CHOLMOD LAPACK::LAPACK Threads::Threads ${CMAKE_DL_LIBS})
if(BARYMAP_TARGET_CLONES)
  target_compile_definitions(barymap_backend PRIVATE BARYMAP_TARGET_CLONES=1)
endif()
# Private headers (sparse/, paper/, the stages) are included relative to src/.
target_include_directories(barymap_backend PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
