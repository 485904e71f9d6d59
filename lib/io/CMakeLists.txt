barymap_library(io
  SOURCES
    src/text_parse.cpp
    src/atomic_file.cpp
    src/graph_io.cpp
    src/trajectory_io.cpp
    src/json.cpp
    src/report.cpp
  PUBLIC_DEPS barymap_backend)
