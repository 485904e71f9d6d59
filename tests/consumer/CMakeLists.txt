# A downstream project: finds the installed barymap package with nothing else, links the back end,
# io and the front end, and reads the installed default configuration.
cmake_minimum_required(VERSION 3.16)
project(barymap_consumer LANGUAGES CXX)
find_package(barymap REQUIRED)  # no components: every dependency of every component
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE barymap::backend barymap::io barymap::frontend)
target_compile_definitions(consumer PRIVATE BARYMAP_DEFAULT_CONFIG="${barymap_DEFAULT_CONFIG}")

# The optional MRPT component, when the package has it: a graph handed over from MRPT.
find_package(barymap QUIET COMPONENTS mrpt)
if(barymap_mrpt_FOUND)
  add_executable(consumer_mrpt main_mrpt.cpp)
  target_link_libraries(consumer_mrpt PRIVATE barymap::mrpt)
endif()
