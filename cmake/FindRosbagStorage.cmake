# Finds ROS 1's bag storage and message serialisation as Debian 12 packages them
# (librosbag-storage-dev, libsensor-msgs-dev), without a ROS installation or catkin. Their own
# CMake configs need catkin; these are the headers and libraries they name.
# Defines RosbagStorage_FOUND and the imported target Rosbag::storage.
find_path(RosbagStorage_INCLUDE_DIR rosbag/bag.h)
find_path(RosbagStorage_SENSOR_MSGS_DIR sensor_msgs/PointCloud2.h)
# rosbag/bag.h includes pluginlib and class_loader headers from their own prefixes.
find_path(RosbagStorage_PLUGINLIB_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
find_path(RosbagStorage_CLASS_LOADER_DIR class_loader/multi_library_class_loader.hpp PATH_SUFFIXES class_loader)
find_path(RosbagStorage_RCPPUTILS_DIR rcpputils/filesystem_helper.hpp PATH_SUFFIXES rcpputils)
find_path(RosbagStorage_RCUTILS_DIR rcutils/types.h PATH_SUFFIXES rcutils)
find_path(RosbagStorage_AMENT_DIR ament_index_cpp/get_resource.hpp PATH_SUFFIXES ament_index_cpp)
set(_rosbag_libs rosbag_storage roslz4 rostime cpp_common roscpp_serialization console_bridge class_loader)
set(RosbagStorage_LIBRARIES "")
foreach(_lib IN LISTS _rosbag_libs)
  find_library(RosbagStorage_${_lib}_LIBRARY ${_lib})
  list(APPEND _rosbag_lib_vars RosbagStorage_${_lib}_LIBRARY)
  list(APPEND RosbagStorage_LIBRARIES ${RosbagStorage_${_lib}_LIBRARY})
endforeach()
find_package(Boost QUIET COMPONENTS filesystem)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(RosbagStorage REQUIRED_VARS
  RosbagStorage_INCLUDE_DIR RosbagStorage_SENSOR_MSGS_DIR RosbagStorage_PLUGINLIB_DIR RosbagStorage_CLASS_LOADER_DIR
  RosbagStorage_RCPPUTILS_DIR RosbagStorage_RCUTILS_DIR RosbagStorage_AMENT_DIR ${_rosbag_lib_vars} Boost_FOUND)
if(RosbagStorage_FOUND AND NOT TARGET Rosbag::storage)
  add_library(Rosbag::storage INTERFACE IMPORTED)
  set_target_properties(Rosbag::storage PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${RosbagStorage_INCLUDE_DIR};${RosbagStorage_SENSOR_MSGS_DIR};${RosbagStorage_PLUGINLIB_DIR};${RosbagStorage_CLASS_LOADER_DIR};${RosbagStorage_RCPPUTILS_DIR};${RosbagStorage_RCUTILS_DIR};${RosbagStorage_AMENT_DIR}"
    INTERFACE_LINK_LIBRARIES "${RosbagStorage_LIBRARIES};Boost::filesystem")
endif()
