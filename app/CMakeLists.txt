add_executable(barymap
  main.cpp
  optimize_command.cpp
  eval_command.cpp
  simulate_graph_command.cpp
  map_command.cpp
  simulate_command.cpp
)
target_link_libraries(barymap PRIVATE barymap_backend barymap_io barymap_sim barymap_frontend barymap_warnings)
if(BARYMAP_WITH_ROSBAG)
  target_link_libraries(barymap PRIVATE barymap_rosbag)
  target_compile_definitions(barymap PRIVATE BARYMAP_WITH_ROSBAG)
endif()
if(BARYMAP_WITH_MRPT)
  target_link_libraries(barymap PRIVATE barymap_mrpt)
  target_compile_definitions(barymap PRIVATE BARYMAP_WITH_MRPT)
endif()
# Installed, it finds barymap's libraries beside it in the prefix.
set_target_properties(barymap PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_compile_definitions(barymap PRIVATE BARYMAP_VERSION="${PROJECT_VERSION}")
install(TARGETS barymap EXPORT barymapTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The Dask runner (Python, needs Dask's distributed): chunks of a map on a cluster.
install(PROGRAMS barymap_dask.py DESTINATION ${CMAKE_INSTALL_BINDIR} RENAME barymap-dask)
