// Front end: preprocessing filters (PCL).
#include <barymap/frontend/registration.hpp>

#include <pcl/common/transforms.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>

namespace barymap::frontend {

Cloud::Ptr cropRange(const Cloud& cloud, double min_range, double max_range) {
  Cloud::Ptr out(new Cloud);
  out->reserve(cloud.size());
  const float lo = static_cast<float>(min_range * min_range), hi = static_cast<float>(max_range * max_range);
  for (const PointT& p : cloud) {
    const float r2 = p.x * p.x + p.y * p.y + p.z * p.z;
    if (r2 >= lo && r2 <= hi) out->push_back(p);
  }
  return out;
}

Cloud::Ptr voxelDownsample(const Cloud& cloud, double leaf) {
  Cloud::Ptr out(new Cloud);
  pcl::VoxelGrid<PointT> grid;
  grid.setInputCloud(cloud.makeShared());
  grid.setLeafSize(static_cast<float>(leaf), static_cast<float>(leaf), static_cast<float>(leaf));
  grid.filter(*out);
  return out;
}

Cloud::Ptr removeOutliers(const Cloud& cloud, int neighbors, double stddev) {
  Cloud::Ptr out(new Cloud);
  pcl::StatisticalOutlierRemoval<PointT> sor;
  sor.setInputCloud(cloud.makeShared());
  sor.setMeanK(neighbors);
  sor.setStddevMulThresh(stddev);
  sor.filter(*out);
  return out;
}

Cloud::Ptr transformed(const Cloud& cloud, const Eigen::Isometry3d& T) {
  Cloud::Ptr out(new Cloud);
  pcl::transformPointCloud(cloud, *out, T.matrix().cast<float>());
  return out;
}

}  // namespace barymap::frontend
