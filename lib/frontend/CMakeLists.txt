# The front end owns PCL. Sources in data-path order: configuration, scan input, preprocessing,
# registration, odometry, keyframes, loop closure, GNSS matching, the pipeline, map export.
barymap_library(frontend
  SOURCES
    src/config.cpp
    src/scan_source.cpp
    src/preprocess.cpp
    src/registration.cpp
    src/parallel_gicp.cpp
    src/odometry.cpp
    src/keyframe_graph.cpp
    src/loop_candidates.cpp
    src/loop_closure.cpp
    src/gnss_matching.cpp
    src/keyframe_clouds.cpp
    src/spill_file.cpp
    src/mapping.cpp
    src/fragment.cpp
    src/map_export.cpp
  PUBLIC_DEPS barymap_backend barymap_io ${BARYMAP_PCL_LIBRARIES}
  PRIVATE_DEPS yaml-cpp ${PCL_IO_LIBRARIES})
target_include_directories(barymap_frontend SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(barymap_frontend PUBLIC ${PCL_DEFINITIONS})
