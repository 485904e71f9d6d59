# ROS 2 bags without ROS: MCAP read from its specification, SQLite through libsqlite3.
barymap_library(rosbag2
  SOURCES
    src/bag_source.cpp
    src/cdr.cpp
    src/mcap.cpp
    src/db3.cpp
  PUBLIC_DEPS barymap_frontend barymap_io
  PRIVATE_DEPS SQLite::SQLite3 PkgConfig::ZSTD PkgConfig::LZ4 yaml-cpp)
