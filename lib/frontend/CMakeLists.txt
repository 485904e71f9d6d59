# The front end owns PCL: four translation units include it (scan input, preprocessing,
# registration, mapping); they compile slowly, so keep PCL out of everything else.
barymap_library(frontend
  SOURCES
    src/config.cpp
    src/loop_candidates.cpp
    src/scan_source.cpp
    src/preprocess.cpp
    src/registration.cpp
    src/mapping.cpp
    src/map_export.cpp
  PUBLIC_DEPS barymap_backend barymap_io ${PCL_LIBRARIES}
  PRIVATE_DEPS yaml-cpp)
target_include_directories(barymap_frontend SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(barymap_frontend PUBLIC ${PCL_DEFINITIONS})
