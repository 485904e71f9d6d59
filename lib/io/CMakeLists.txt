barymap_library(io
  SOURCES
    src/text_parse.cpp
    src/atomic_file.cpp
    src/graph_io.cpp
    src/trajectory_io.cpp
    src/json.cpp
    src/report.cpp
    src/point_cloud_io.cpp
    src/gnss_io.cpp
    src/scan_readers.cpp
    src/output_folder.cpp
    src/suggest.cpp
    src/las_io.cpp
    src/ros_messages.cpp
  PUBLIC_DEPS barymap_backend
  PRIVATE_DEPS ZLIB::ZLIB GeographicLib::GeographicLib)
