# Benchmark programs print figures; they are not timed tests. Ceres (libceres-dev) is optional and
# benchmark-only: without it the nonlinear baseline column is left out.
find_package(Ceres QUIET)
add_executable(backend_benchmark backend_benchmark.cpp)
target_link_libraries(backend_benchmark PRIVATE barymap_backend barymap_io barymap_sim barymap_warnings)
target_compile_definitions(backend_benchmark PRIVATE
  BARYMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
if(Ceres_FOUND)
  target_sources(backend_benchmark PRIVATE ceres_baseline.cpp)
  # The system BLAS (libblas.so.3) named before Ceres: Debian's Ceres brings ATLAS's libf77blas as
  # a direct dependency, which would otherwise answer the back end's dtrsm/dsyrk in this program
  # (LD_DEBUG=bindings showed it; barymap itself binds libblas.so.3).
  target_link_libraries(backend_benchmark PRIVATE "-Wl,--no-as-needed" blas "-Wl,--as-needed" Ceres::ceres)
  target_compile_definitions(backend_benchmark PRIVATE BARYMAP_HAVE_CERES)
  message(STATUS "backend_benchmark: Ceres ${Ceres_VERSION} baseline enabled")
else()
  message(STATUS "backend_benchmark: Ceres not found, no nonlinear baseline")
endif()

add_executable(outlier_benchmark outlier_benchmark.cpp)
target_link_libraries(outlier_benchmark PRIVATE barymap_backend barymap_io barymap_sim barymap_warnings)
target_compile_definitions(outlier_benchmark PRIVATE BARYMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")

add_executable(gnss_benchmark gnss_benchmark.cpp)
target_link_libraries(gnss_benchmark PRIVATE barymap_backend barymap_sim barymap_warnings)
