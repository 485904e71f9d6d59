cmake_minimum_required(VERSION 3.16)
# C is enabled as well as CXX: PCL's CMake config pulls in VTK, which looks for MPI::MPI_C.
project(barymap VERSION 0.2.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Shared libraries keep the private dependencies (CHOLMOD) out of a consumer's link line.
option(BUILD_SHARED_LIBS "Build shared libraries" ON)
option(BARYMAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(BARYMAP_BUILD_BENCHMARKS "Build the benchmark programs (needs Ceres for the nonlinear baseline)" ON)
# Sanitizers for every target, the tests and the find_package consumer: address,undefined or
# thread.
set(BARYMAP_SANITIZE "" CACHE STRING "Sanitizers to build with (e.g. address,undefined or thread)")
# OFF compiles the small factorisation kernels for the build's own target only (its -march).
option(BARYMAP_TARGET_CLONES "Compile the small factorisation kernels for several x86-64 levels" ON)
if(BARYMAP_SANITIZE)
  add_compile_options(-fsanitize=${BARYMAP_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${BARYMAP_SANITIZE})
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
include(BarymapLibrary)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)
find_package(Threads REQUIRED)
find_package(LAPACK REQUIRED)  # dense kernels of the block Cholesky (CHOLMOD needs them too)
find_package(ZLIB REQUIRED)
find_package(GeographicLib REQUIRED)
# Optional integrations, on when their Debian packages are installed (.ci/setup installs them).
find_package(RosbagStorage QUIET)
option(BARYMAP_WITH_ROSBAG "Read ROS 1 bags (needs librosbag-storage-dev, libsensor-msgs-dev)" ${RosbagStorage_FOUND})
if(BARYMAP_WITH_ROSBAG AND NOT RosbagStorage_FOUND)
  message(FATAL_ERROR "BARYMAP_WITH_ROSBAG: librosbag-storage-dev and libsensor-msgs-dev were not found")
endif()
# ROS 2 bags need no ROS either: SQLite, zstd and lz4 (libsqlite3-dev, libzstd-dev, liblz4-dev).
find_package(SQLite3 QUIET)
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(ZSTD QUIET IMPORTED_TARGET libzstd)
  pkg_check_modules(LZ4 QUIET IMPORTED_TARGET liblz4)
endif()
if(SQLite3_FOUND AND ZSTD_FOUND AND LZ4_FOUND)
  set(_barymap_rosbag2_found ON)
else()
  set(_barymap_rosbag2_found OFF)
endif()
option(BARYMAP_WITH_ROSBAG2 "Read ROS 2 bags (needs libsqlite3-dev, libzstd-dev, liblz4-dev)" ${_barymap_rosbag2_found})
if(BARYMAP_WITH_ROSBAG2 AND NOT _barymap_rosbag2_found)
  message(FATAL_ERROR "BARYMAP_WITH_ROSBAG2: libsqlite3-dev, libzstd-dev and liblz4-dev were not all found")
endif()
find_package(mrpt-maps QUIET)
find_package(mrpt-graphs QUIET)
if(mrpt-maps_FOUND AND mrpt-graphs_FOUND)
  set(_barymap_mrpt_found ON)
else()
  set(_barymap_mrpt_found OFF)
endif()
option(BARYMAP_WITH_MRPT "MRPT integration: rawlogs, simple maps, graphs (needs libmrpt-dev 2.5)" ${_barymap_mrpt_found})
if(BARYMAP_WITH_MRPT AND NOT _barymap_mrpt_found)
  message(FATAL_ERROR "BARYMAP_WITH_MRPT: MRPT (libmrpt-dev) was not found")
endif()
find_package(yaml-cpp REQUIRED)
# PCL is the front end's alone (lib/frontend); its CMake config is slow and noisy, so only the
# components used are requested.
find_package(PCL 1.10 REQUIRED COMPONENTS common io filters kdtree search registration)
# The library links only what it uses: scans are read and maps written by barymap's own readers and
# writers, not pcl_io (and VTK behind it); a test writes PLY scans with pcl_io.
set(BARYMAP_PCL_LIBRARIES ${PCL_COMMON_LIBRARIES} ${PCL_FILTERS_LIBRARIES} ${PCL_KDTREE_LIBRARIES}
    ${PCL_SEARCH_LIBRARIES} ${PCL_REGISTRATION_LIBRARIES})

# Warnings are PRIVATE to each of our targets, never pushed onto consumers. Our own code uses no
# deprecated name (the back end's old names are for other code, backend/old_names.hpp).
add_library(barymap_warnings INTERFACE)
target_compile_options(barymap_warnings INTERFACE -Wall -Wextra -Wpedantic -Werror=deprecated-declarations)

add_subdirectory(lib)
add_subdirectory(app)

if(BARYMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- install and the exported CMake package `barymap::` ----
install(EXPORT barymapTargets
  NAMESPACE barymap::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barymap)
configure_package_config_file(cmake/barymapConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/barymapConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barymap)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/barymapConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES config/default.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/barymap)
install(FILES
  ${CMAKE_CURRENT_BINARY_DIR}/barymapConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/barymapConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/barymap)
