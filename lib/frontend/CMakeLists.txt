# The front end owns PCL. Sources in data-path order: configuration, scan input, preprocessing,
# registration, odometry, keyframes, loop closure, GNSS matching, the pipeline, map export.
# FLANN's index (flann_kdtree.cpp) serialises with LZ4, which FLANN's CMake target does not carry.
find_library(BARYMAP_LZ4_LIBRARY lz4 REQUIRED)
barymap_library(frontend
  SOURCES
    src/config.cpp
    src/scan_source.cpp
    src/preprocess.cpp
    src/registration.cpp
    src/parallel_gicp.cpp
    src/flann_kdtree.cpp
    src/odometry.cpp
    src/keyframe_graph.cpp
    src/loop_candidates.cpp
    src/loop_closure.cpp
    src/loop_tasks.cpp
    src/gnss_matching.cpp
    src/keyframe_clouds.cpp
    src/spill_file.cpp
    src/parallel.cpp
    src/mapper.cpp
    src/chunked_mapping.cpp
    src/drives.cpp
    src/mapping.cpp
    src/fragment.cpp
    src/merge.cpp
    src/map_assembly.cpp
    src/map_tasks.cpp
    src/map_export.cpp
    src/report.cpp
    src/report_html.cpp
  PUBLIC_DEPS barymap_backend barymap_io ${BARYMAP_PCL_LIBRARIES}
  PRIVATE_DEPS yaml-cpp ${BARYMAP_LZ4_LIBRARY})
target_include_directories(barymap_frontend SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(barymap_frontend PUBLIC ${PCL_DEFINITIONS})
