# Each module of the library is its own target, in data-path order.
#   backend/  pose graph and the linear barycentric solver (Eigen + CHOLMOD, never PCL)
#   io/       graph and trajectory file formats, reports, atomic file writes
#   frontend/ scans -> preprocessing -> registration -> keyframes -> loop closure -> map (PCL)
add_subdirectory(backend)
add_subdirectory(io)
add_subdirectory(frontend)
#   sim/      synthetic data with known truth: pose graphs, LiDAR scans, GNSS
add_subdirectory(sim)
#   rosbag/   optional: ROS 1 bags (PointCloud2 scans, NavSatFix fixes), when rosbag_storage is found
if(BARYMAP_WITH_ROSBAG)
  add_subdirectory(rosbag)
endif()
#   rosbag2/  optional: ROS 2 bags (MCAP and SQLite storage), when SQLite, zstd and lz4 are found
if(BARYMAP_WITH_ROSBAG2)
  add_subdirectory(rosbag2)
endif()
#   mrpt/     optional: MRPT 2.5 rawlogs in, simple maps out, poses and graphs both ways
if(BARYMAP_WITH_MRPT)
  add_subdirectory(mrpt)
endif()
