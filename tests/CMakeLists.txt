find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest executable per area, registered with CTest.
function(barymap_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main barymap_warnings)
  # support/scratch.hpp: the suite's files stay in its build tree
  target_compile_definitions(${name} PRIVATE BARYMAP_TEST_SCRATCH="${CMAKE_CURRENT_BINARY_DIR}/scratch")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

barymap_test(test_backend
  backend/test_barycentric.cpp
  backend/test_scale.cpp
  backend/test_solve.cpp
  backend/test_metrics.cpp
  backend/test_outliers.cpp
  backend/test_gnss.cpp
  backend/test_block_cholesky.cpp
  backend/test_edge_normals.cpp
  backend/test_optimize.cpp)
target_link_libraries(test_backend PRIVATE barymap_backend barymap_sim)
# Some test the back end's internals (sparse/, paper/, edge normals, frames) directly.
target_include_directories(test_backend PRIVATE ${PROJECT_SOURCE_DIR}/lib/backend/src)

barymap_test(test_io
  io/test_graph_io.cpp
  io/test_trajectory_io.cpp
  io/test_gnss_io.cpp
  io/test_scan_readers.cpp
  io/test_json.cpp
  io/test_las.cpp)
target_link_libraries(test_io PRIVATE barymap_io barymap_sim)

barymap_test(test_app app/test_cli.cpp app/test_robustness.cpp app/test_report_html.cpp)
target_link_libraries(test_app PRIVATE barymap_io barymap_sim)
target_compile_definitions(test_app PRIVATE
  BARYMAP_EXE="$<TARGET_FILE:barymap>"
  BARYMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
add_dependencies(test_app barymap)

# A separate CMake project links the installed package: install to a scratch prefix, configure,
# build and run the consumer.
add_test(NAME find_package_consumer
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
    -DGENERATOR=${CMAKE_GENERATOR}
    -DSANITIZE=${BARYMAP_SANITIZE}
    -DWITH_MRPT=${BARYMAP_WITH_MRPT}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(find_package_consumer PROPERTIES TIMEOUT 600)

if(BARYMAP_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

barymap_test(test_frontend_units frontend/test_frontend_units.cpp frontend/test_pipeline_parts.cpp
             frontend/test_fragment_records.cpp frontend/test_mapper.cpp)
target_link_libraries(test_frontend_units PRIVATE barymap_frontend barymap_sim ${PCL_IO_LIBRARIES})
target_include_directories(test_frontend_units PRIVATE ${PROJECT_SOURCE_DIR}/lib/frontend/src)
target_compile_definitions(test_frontend_units PRIVATE
  BARYMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BARYMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")

barymap_test(test_mapping_e2e frontend/test_mapping_e2e.cpp)
target_link_libraries(test_mapping_e2e PRIVATE barymap_frontend barymap_sim yaml-cpp GeographicLib::GeographicLib)
target_compile_definitions(test_mapping_e2e PRIVATE
  BARYMAP_EXE="$<TARGET_FILE:barymap>"
  BARYMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
add_dependencies(test_mapping_e2e barymap)

barymap_test(test_chunked_mapping frontend/test_chunked_mapping.cpp)
target_link_libraries(test_chunked_mapping PRIVATE barymap_frontend yaml-cpp)
target_compile_definitions(test_chunked_mapping PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>")
add_dependencies(test_chunked_mapping barymap)

barymap_test(test_fragments frontend/test_fragments.cpp)
target_link_libraries(test_fragments PRIVATE barymap_frontend yaml-cpp)
target_compile_definitions(test_fragments PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>")
add_dependencies(test_fragments barymap)

barymap_test(test_multi_drive frontend/test_multi_drive.cpp)
target_link_libraries(test_multi_drive PRIVATE barymap_frontend barymap_sim yaml-cpp)
target_compile_definitions(test_multi_drive PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>")
add_dependencies(test_multi_drive barymap)

# The Dask runner against a real scheduler and three workers (Debian's python3-distributed is for
# Debian's interpreter; skipped, exit 77, where Dask is missing).
find_program(BARYMAP_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT BARYMAP_SYSTEM_PYTHON3)
  find_program(BARYMAP_SYSTEM_PYTHON3 python3 REQUIRED)
endif()
add_test(NAME DaskRunner.WorkersKilledMidChunkVerifyAndAssembleGiveTheLocalRun
         COMMAND ${BARYMAP_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/dask/test_dask_runner.py
                 $<TARGET_FILE:barymap> ${PROJECT_SOURCE_DIR}/app/barymap_dask.py)
set_tests_properties(DaskRunner.WorkersKilledMidChunkVerifyAndAssembleGiveTheLocalRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)

if(BARYMAP_WITH_ROSBAG)
  barymap_test(test_rosbag rosbag/test_rosbag.cpp)
  target_link_libraries(test_rosbag PRIVATE barymap_rosbag Rosbag::storage yaml-cpp)
  target_compile_definitions(test_rosbag PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>")
  add_dependencies(test_rosbag barymap)
endif()

if(BARYMAP_WITH_ROSBAG2)
  # Bags written by other implementations need rosbags and mcap (pip; .ci/setup puts them in
  # .venv-tests): the tests that use them skip, saying so, when they are not there.
  set(_venv_python ${PROJECT_SOURCE_DIR}/.venv-tests/bin/python3)
  if(NOT EXISTS ${_venv_python})
    set(_venv_python ${BARYMAP_SYSTEM_PYTHON3})
  endif()
  barymap_test(test_rosbag2 rosbag2/test_rosbag2.cpp)
  target_link_libraries(test_rosbag2 PRIVATE barymap_rosbag2 yaml-cpp PkgConfig::ZSTD PkgConfig::LZ4)
  target_compile_definitions(test_rosbag2 PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>"
    BARYMAP_TEST_PYTHON="${_venv_python}" BARYMAP_WRITE_BAGS="${CMAKE_CURRENT_SOURCE_DIR}/rosbag2/write_bags.py")
  add_dependencies(test_rosbag2 barymap)
endif()

if(BARYMAP_WITH_MRPT)
  barymap_test(test_mrpt mrpt/test_mrpt.cpp)
  target_link_libraries(test_mrpt PRIVATE barymap_mrpt barymap_sim mrpt::maps mrpt::obs yaml-cpp)
  target_compile_definitions(test_mrpt PRIVATE BARYMAP_EXE="$<TARGET_FILE:barymap>")
  add_dependencies(test_mrpt barymap)
endif()

# Fuzzing every reader with a mutation driver of our own: the regression corpus (every input that
# once crashed, hung or lied) replayed on every run, and a short mutation campaign with a fixed
# seed. Longer campaigns: build/tests/fuzz_readers mutate --cases N --seed S.
add_executable(fuzz_readers fuzz/fuzz_readers.cpp)
target_link_libraries(fuzz_readers PRIVATE barymap_frontend barymap_sim barymap_warnings)
if(BARYMAP_WITH_ROSBAG2)
  target_link_libraries(fuzz_readers PRIVATE barymap_rosbag2 SQLite::SQLite3 PkgConfig::ZSTD PkgConfig::LZ4)
  target_compile_definitions(fuzz_readers PRIVATE BARYMAP_WITH_ROSBAG2)
endif()
add_test(NAME fuzz_corpus_replay COMMAND fuzz_readers replay ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
add_test(NAME fuzz_mutation_smoke COMMAND fuzz_readers mutate --cases 150 --seed 20261217)
set_tests_properties(fuzz_corpus_replay fuzz_mutation_smoke PROPERTIES TIMEOUT 900)
