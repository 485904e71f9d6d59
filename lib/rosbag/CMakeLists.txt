# ROS 1 bags without ROS: Debian's rosbag_storage and sensor_msgs (found by cmake/FindRosbagStorage).
barymap_library(rosbag
  SOURCES
    src/bag_source.cpp
  PUBLIC_DEPS barymap_frontend barymap_io
  PRIVATE_DEPS Rosbag::storage)
