barymap_library(sim
  SOURCES src/pose_graph_sim.cpp
  PUBLIC_DEPS barymap_backend)
