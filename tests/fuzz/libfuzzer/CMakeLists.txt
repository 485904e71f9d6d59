# libFuzzer harnesses of every reader, coverage-guided (bash .ci/fuzz builds and runs them).
# Configured with clang on its own: the readers' sources are compiled here with coverage and
# ASan/UBSan; what they call and is not fuzzed (the back end's pose graph) comes from the main
# build's shared library (BARYMAP_BUILD_DIR).
cmake_minimum_required(VERSION 3.16)
project(barymap_libfuzzer C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(BARYMAP_BUILD_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../../../build" CACHE PATH "barymap's main build (for libbarymap_backend)")
get_filename_component(root "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
list(APPEND CMAKE_MODULE_PATH "${root}/cmake")
find_package(GeographicLib REQUIRED)
find_library(BARYMAP_BACKEND barymap_backend PATHS "${BARYMAP_BUILD_DIR}/lib/backend" NO_DEFAULT_PATH REQUIRED)

# clang also reports the back end's deprecated old names through io's using-directives, where
# g++ (the main build, -Werror) does not: not this build's concern.
set(sanitize -fsanitize=address,undefined -fno-sanitize-recover=all -g -O1 -Wno-deprecated-declarations)
add_library(readers STATIC
  ${root}/lib/io/src/text_parse.cpp
  ${root}/lib/io/src/atomic_file.cpp
  ${root}/lib/io/src/scan_readers.cpp
  ${root}/lib/io/src/graph_io.cpp
  ${root}/lib/io/src/trajectory_io.cpp
  ${root}/lib/io/src/gnss_io.cpp
  ${root}/lib/io/src/json.cpp
  ${root}/lib/io/src/ros_messages.cpp
  ${root}/lib/rosbag2/src/cdr.cpp
  ${root}/lib/rosbag2/src/mcap.cpp
  ${root}/lib/rosbag2/src/db3.cpp)
target_compile_options(readers PUBLIC ${sanitize} PRIVATE -fsanitize=fuzzer-no-link)
target_link_options(readers PUBLIC -fsanitize=address,undefined)
target_include_directories(readers PUBLIC ${root}/lib/io/include ${root}/lib/backend/include ${root}/lib/rosbag2/src
                                          ${root}/lib/io/src)
target_link_libraries(readers PUBLIC Eigen3::Eigen ${BARYMAP_BACKEND} GeographicLib::GeographicLib SQLite::SQLite3
                                     PkgConfig::ZSTD PkgConfig::LZ4)

foreach(target pcd ply bin g2o trajectory gnss cdr mcap db3)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${target} PRIVATE readers)
  set_target_properties(fuzz_${target} PROPERTIES BUILD_RPATH "${BARYMAP_BUILD_DIR}/lib/backend")
endforeach()
