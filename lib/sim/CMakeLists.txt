barymap_library(sim
  SOURCES
    src/pose_graph_sim.cpp
    src/lidar_sim.cpp
    src/gnss_drive_sim.cpp
  PUBLIC_DEPS barymap_backend barymap_io
  PRIVATE_DEPS GeographicLib::GeographicLib)
