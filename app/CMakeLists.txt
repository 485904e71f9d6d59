# `barymap`: every command; the back-end ones (optimize, eval, simulate-graph) and simulate run in
# it, without the front end's libraries, and map, map-chunk and merge are handed to
# `barymap-mapping` beside it (PCL, MRPT, ROS), so a small optimize starts in milliseconds.
add_executable(barymap
  main.cpp
  optimize_command.cpp
  eval_command.cpp
  simulate_graph_command.cpp
  simulate_command.cpp
)
target_link_libraries(barymap PRIVATE barymap_backend barymap_io barymap_sim barymap_warnings)
add_executable(barymap-mapping mapping_main.cpp map_command.cpp)
target_link_libraries(barymap-mapping PRIVATE barymap_backend barymap_io barymap_frontend barymap_warnings)
if(BARYMAP_WITH_ROSBAG)
  target_link_libraries(barymap-mapping PRIVATE barymap_rosbag)
  target_compile_definitions(barymap-mapping PRIVATE BARYMAP_WITH_ROSBAG)
endif()
if(BARYMAP_WITH_ROSBAG2)
  target_link_libraries(barymap-mapping PRIVATE barymap_rosbag2)
  target_compile_definitions(barymap-mapping PRIVATE BARYMAP_WITH_ROSBAG2)
endif()
if(BARYMAP_WITH_MRPT)
  # MRPT as a module barymap-mapping loads for rawlogs and --simplemap only: beside it in the
  # build tree, in <libdir>/barymap installed.
  add_library(barymap-mrpt MODULE mrpt_plugin.cpp)
  target_link_libraries(barymap-mrpt PRIVATE barymap_mrpt barymap_warnings)
  set_target_properties(barymap-mrpt PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
                                                CXX_VISIBILITY_PRESET hidden
                                                INSTALL_RPATH "$ORIGIN/..")
  target_sources(barymap-mapping PRIVATE mrpt_module.cpp)
  target_link_libraries(barymap-mapping PRIVATE ${CMAKE_DL_LIBS})
  file(RELATIVE_PATH _mrpt_module_dir ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR}/barymap)
  target_compile_definitions(barymap-mapping PRIVATE BARYMAP_WITH_MRPT BARYMAP_MRPT_MODULE="barymap-mrpt.so"
                                                     BARYMAP_MRPT_MODULE_INSTALLED="${_mrpt_module_dir}")
  add_dependencies(barymap-mapping barymap-mrpt)
  install(TARGETS barymap-mrpt LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/barymap)
endif()
add_dependencies(barymap barymap-mapping)  # building barymap builds the whole tool
foreach(exe barymap barymap-mapping)
  # Installed, they find barymap's libraries beside them in the prefix.
  set_target_properties(${exe} PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
  target_compile_definitions(${exe} PRIVATE BARYMAP_VERSION="${PROJECT_VERSION}")
endforeach()
install(TARGETS barymap barymap-mapping EXPORT barymapTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The Dask runner (Python, needs Dask's distributed): chunks of a map on a cluster.
install(PROGRAMS barymap_dask.py DESTINATION ${CMAKE_INSTALL_BINDIR} RENAME barymap-dask)
