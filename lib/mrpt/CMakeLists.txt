# MRPT 2.5 interop: rawlogs as a scan source, simple maps out, poses and graphs both ways.
barymap_library(mrpt
  SOURCES
    src/conversions.cpp
    src/rawlog_source.cpp
  PUBLIC_DEPS barymap_frontend barymap_backend barymap_io mrpt::poses mrpt::graphs
  PRIVATE_DEPS mrpt::obs mrpt::maps)
