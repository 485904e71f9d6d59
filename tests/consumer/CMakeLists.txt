# A downstream project: finds the installed barymap package and links the back end.
cmake_minimum_required(VERSION 3.16)
project(barymap_consumer LANGUAGES CXX)
find_package(barymap REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE barymap::backend barymap::io)
